/* crmgen SIL flight computer, time: each sample's time stamp against the last accepted one, the sample-period
 * watchdog the scheduler runs with fcu_tick, and the times the ground-link messages carry. */
#include "fcu_internal.h"

/* The time stamp of a sample against the last accepted one: 1 (take it) or 0 (refused, counted). */
int fcu_time_accept(uint64_t t_us)
{
    const uint64_t p = (uint64_t)fcu_axes_period_us;
    if (fcu_state.have_sample != 0u) {
        if ((t_us <= fcu_state.last_sample_us) || ((t_us - fcu_state.last_sample_us) < p)) {
            /* repeated, older, or early: stepping on it would run the loop off its rate */
            fcu_count_add(&fcu_state.status.counters.time_stale, 1u);
            return 0;
        }
        fcu_count_add(&fcu_state.status.counters.time_gap, ((t_us - fcu_state.last_sample_us) / p) - 1u);
    }
    fcu_state.have_sample = 1u;
    fcu_state.last_sample_us = t_us;
    fcu_state.wd_rx = 1u;
    if ((fcu_state.status.flags & FCU_FLAG_SENSOR_LOST) != 0u) {
        fcu_state.status.flags &= ~FCU_FLAG_SENSOR_LOST;
        fcu_gcs_status_all(1u); /* the recovery, as the loss, reaches the ground at once */
    }
    return 1;
}

/* IMU_TIME's 32-bit TIME_US (wraps after 71.6 min) to 64 bits, nearest to the last accepted sample's time
 * (or the scheduler's, before the first): a stamp up to 2^31 us older comes out older, so it is refused. */
uint64_t fcu_time_unwrap_us(uint32_t stamp)
{
    uint64_t ref;
    if (fcu_state.have_sample != 0u) {
        ref = fcu_state.last_sample_us;
    } else if (fcu_state.wd_started != 0u) {
        ref = fcu_state.status.tick_us;
    } else {
        return (uint64_t)stamp;
    }
    const uint32_t d = stamp - (uint32_t)(ref & 0xFFFFFFFFu);
    if (d < 0x80000000u) {
        return ref + (uint64_t)d;
    }
    const uint64_t back = 0x100000000u - (uint64_t)d;
    return (back > ref) ? 0u : (ref - back);
}

void fcu_tick(uint64_t now_us)
{
    const uint64_t p = (uint64_t)fcu_axes_period_us;
    if (fcu_state.wd_started == 0u) {
        fcu_state.wd_started = 1u;
        fcu_state.wd_rx_us = now_us;
    } else if (now_us < fcu_state.status.tick_us) {
        return;
    }
    fcu_state.status.tick_us = now_us;
    if (fcu_state.wd_rx != 0u) {
        fcu_state.wd_rx = 0u;
        fcu_state.wd_rx_us = now_us;
        fcu_state.wd_counted = 0u;
        if ((fcu_state.last_sample_us <= now_us) && ((now_us - fcu_state.last_sample_us) >= p)) {
            fcu_count_add(&fcu_state.status.counters.sample_late, 1u);
            fcu_state.status.flags |= FCU_FLAG_SAMPLE_LATE;
        } else {
            fcu_state.status.flags &= ~FCU_FLAG_SAMPLE_LATE;
        }
        return;
    }
    const uint64_t overdue = (now_us - fcu_state.wd_rx_us) / p;
    if (overdue > fcu_state.wd_counted) {
        fcu_count_add(&fcu_state.status.counters.sample_missed, overdue - fcu_state.wd_counted);
        fcu_state.wd_counted = overdue;
    }
    if (overdue < (uint64_t)FCU_SENSOR_LOST_PERIODS) {
        return;
    }
    if ((fcu_state.status.flags & FCU_FLAG_SENSOR_LOST) == 0u) {
        /* Declared: no step runs, so the servos hold the last command and Theta does not move (the design's
         * answer to a sample it cannot trust); the ground is told now, and every FCU_STATUS_DIV periods. */
        fcu_state.status.flags |= FCU_FLAG_SENSOR_LOST;
        fcu_count_add(&fcu_state.status.counters.sensor_lost, 1u);
        fcu_gcs_heartbeat_all();
        fcu_gcs_status_all(1u);
        fcu_state.wd_status_next = overdue + FCU_STATUS_DIV;
    } else if (overdue >= fcu_state.wd_status_next) {
        fcu_gcs_status_all(0u);
        fcu_state.wd_status_next = overdue + FCU_STATUS_DIV;
    } else {
        /* lost, status not due */
    }
}

/* The FCU's time now: the scheduler's, when it is ahead of the last sample. */
uint64_t fcu_time_now_us(void)
{
    const fcu_status_t *const s = &fcu_state.status;
    return (s->tick_us > s->t_us) ? s->tick_us : s->t_us;
}

/* Time of a message: the FCU's time now (a message sent while the sensors are lost or late says when it was
 * sent). */
uint32_t fcu_time_msg_ms(void)
{
    return (uint32_t)(fcu_time_now_us() / 1000u);
}

/* Time of the step that will take a command received now: one period after the last accepted sample or
 * the scheduler's last tick, whichever is later (0 before either: the first step). */
uint32_t fcu_time_next_step_ms(void)
{
    const uint64_t p = (uint64_t)fcu_axes_period_us;
    const uint64_t a = (fcu_state.have_sample != 0u) ? (fcu_state.last_sample_us + p) : 0u;
    const uint64_t b = (fcu_state.wd_started != 0u) ? (fcu_state.status.tick_us + p) : 0u;
    return (uint32_t)(((a > b) ? a : b) / 1000u);
}

