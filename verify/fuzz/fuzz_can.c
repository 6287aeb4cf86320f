/* libFuzzer harness: the FCU's CAN receive path (sil/fcu/fcu_can.c: frame validation by identifier, length,
 * CRC-8 and rolling counter, then the cantools-generated decoders of sil/can/ghv.dbc), and the steps it
 * triggers. The input is a sequence of 11-byte records: a selector, a length, 8 data bytes and a flag.
 * The selector picks one of the DBC's identifiers (or, above 0xE0, an arbitrary 11-bit one); flag bit 0
 * replaces data[7] by the right CRC so that frames get past the checksum and into the decoders (a fuzzer
 * finds one byte by itself only slowly); the length is any value 0..255, the data any bytes. After every
 * frame that closes a sample set the checks of fuzz_fcu.h run. */
#include "fuzz_fcu.h"

static const uint32_t ids[] = {
    GHV_IMU_RATES_FRAME_ID, GHV_IMU_ATT_FRAME_ID, GHV_IMU_ACC_FRAME_ID, GHV_ADS_AIR_FRAME_ID,
    GHV_IMU_TIME_FRAME_ID, GHV_SRV_FB_ELEV_FRAME_ID, GHV_SRV_FB_AIL_FRAME_ID, GHV_SRV_FB_RUD_FRAME_ID,
    GHV_SRV_CMD_ELEV_FRAME_ID,
};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz_reader_t r = { data, size, 0u };
    fz_fcu_init();
    while (fz_more(&r)) {
        uint8_t sel = fz_u8(&r);
        uint8_t len = fz_u8(&r);
        uint8_t d[8];
        for (unsigned i = 0u; i < 8u; ++i) {
            d[i] = fz_u8(&r);
        }
        uint8_t flag = fz_u8(&r);
        uint32_t id = (sel < 0xE0u) ? ids[sel % (sizeof ids / sizeof ids[0])]
                                    : (((uint32_t)(sel & 0x1Fu) << 6) | (uint32_t)(d[0] & 0x3Fu));
        if ((flag & 1u) != 0u) {
            d[7] = fcu_crc8(id, d);
        }
        if ((flag & 2u) != 0u) {
            len = 8u;
        }
        int rc = fcu_can_rx(id, d, len);
        FZ_CHECK(rc >= FCU_RX_REPEATED && rc <= FCU_RX_STEPPED, "fcu_can_rx returned %d", rc);
        if (rc == FCU_RX_STEPPED) {
            fz_fcu_check();
        }
    }
    fz_fcu_check();
    return 0;
}
