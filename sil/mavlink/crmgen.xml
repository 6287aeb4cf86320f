<?xml version="1.0"?>
<!-- crmgen project dialect: the adaptive flight code's telemetry and set-points, on top of common.xml.
     Message IDs 54000-54009 are reserved for this dialect (no collision with the dialects pymavlink ships). -->
<mavlink>
  <include>common.xml</include>
  <version>3</version>
  <dialect>0</dialect>
  <enums>
    <enum name="CRM_SETPOINT_RESULT">
      <description>Answer of the flight computer to CRM_SETPOINT.</description>
      <entry value="0" name="CRM_SETPOINT_ACCEPTED"><description>Set-point accepted and in use from the next step.</description></entry>
      <entry value="1" name="CRM_SETPOINT_REJECTED_RANGE"><description>A command is outside its declared range or not finite; the previous set-point stays.</description></entry>
    </enum>
    <enum name="CRM_MODE">
      <description>HEARTBEAT.custom_mode of the flight computer (with MAV_MODE_FLAG_CUSTOM_MODE_ENABLED in base_mode). Numbered from 100: pymavlink's mode_string_v10, and so MAVProxy, read every fixed-wing custom mode below that as an ArduPlane mode name; these show as Mode(100) to Mode(103). A ground station sets BASELINE or ADAPTIVE with COMMAND_LONG MAV_CMD_DO_SET_MODE (param1 MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2 the mode), SET_MODE, or CRM_SETPOINT.adapt; the other two are states the flight computer enters by itself.</description>
      <entry value="100" name="CRM_MODE_BASELINE"><description>Baseline flight code only: the adaptive laws off, Theta held at 0 (on a change from ADAPTIVE, faded out to 0 over the flight computer's FCU_ADAPT_FADE_US, 1 s, so that the surfaces do not step).</description></entry>
      <entry value="101" name="CRM_MODE_ADAPTIVE"><description>Adaptive laws running (eq. 45).</description></entry>
      <entry value="102" name="CRM_MODE_ADAPT_FROZEN"><description>Adaptation enabled but frozen: the flight code refused the last step's input (a missing or invalid measurement) and held its command and Theta.</description></entry>
      <entry value="103" name="CRM_MODE_HOLD"><description>Sensors lost (CRM_STATUS_SENSOR_LOST): no step runs, the servos hold the last command, Theta does not move.</description></entry>
    </enum>
    <enum name="CRM_COMMAND_KIND">
      <description>What gave the command a CRM_COMMAND announces.</description>
      <entry value="0" name="CRM_COMMAND_SETPOINT"><description>A CRM_SETPOINT taken.</description></entry>
      <entry value="1" name="CRM_COMMAND_MODE"><description>A mode command taken: MAV_CMD_DO_SET_MODE or SET_MODE.</description></entry>
    </enum>
    <enum name="CRM_STATUS_FLAGS" bitmask="true">
      <description>Faults the flight computer declares now (CRM_STATUS.flags). Each has a counter of its own in CRM_STATUS that keeps what happened after the flag clears.</description>
      <entry value="1" name="CRM_STATUS_SENSOR_LOST"><description>No sensor sample accepted for FCU_SENSOR_LOST_PERIODS sample periods of the scheduler's time: the FCU does not step, the servos hold the last command, adaptation does not run. Clears at the next accepted sample.</description></entry>
      <entry value="2" name="CRM_STATUS_SURF_ELEV"><description>Elevator does not follow its command: |command - reported position| beyond the tracking band for FCU_SURF_FAULT_SAMPLES feedback samples in a row.</description></entry>
      <entry value="4" name="CRM_STATUS_SURF_AIL"><description>Aileron does not follow its command (as CRM_STATUS_SURF_ELEV).</description></entry>
      <entry value="8" name="CRM_STATUS_SURF_RUD"><description>Rudder does not follow its command (as CRM_STATUS_SURF_ELEV).</description></entry>
      <entry value="16" name="CRM_STATUS_SAMPLE_LATE"><description>The newest accepted sample was one sample period or more older than the scheduler's time at the last tick.</description></entry>
      <entry value="32" name="CRM_STATUS_TRIM_REFUSED"><description>The flight code refused the configured trim: do not fly.</description></entry>
    </enum>
  </enums>
  <messages>
    <message id="54000" name="CRM_SETPOINT">
      <description>Ground to flight computer: roll-angle and pitch-rate commands of the CRM controllers, and whether adaptation runs. Answered by CRM_SETPOINT_ACK.</description>
      <field type="uint8_t" name="target_system">System ID</field>
      <field type="uint8_t" name="target_component">Component ID</field>
      <field type="uint16_t" name="seq">Set-point sequence number, echoed in the answer</field>
      <field type="float" name="phi_cmd" units="rad">Roll-angle command (lateral axis)</field>
      <field type="float" name="q_cmd" units="rad/s">Pitch-rate command (longitudinal axis)</field>
      <field type="uint8_t" name="adapt">1: adaptive laws run; 0: baseline only (Theta held at 0)</field>
    </message>
    <message id="54001" name="CRM_SETPOINT_ACK">
      <description>Flight computer to ground: answer to CRM_SETPOINT.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Simulation time of the step that takes the set-point: the sample period after the last step (or the scheduler's last tick, whichever is later), the first step's time 0 before any</field>
      <field type="uint16_t" name="seq">Sequence number of the answered CRM_SETPOINT</field>
      <field type="uint8_t" name="result" enum="CRM_SETPOINT_RESULT">Result</field>
    </message>
    <message id="54005" name="CRM_COMMAND">
      <description>Flight computer to ground, on every ground link: the command it flies from the step at time_boot_ms on, sent whenever it takes a set-point or a mode command from any link, so that every station, and the SIL's record, knows what was commanded and when.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Simulation time of the step that takes it (as CRM_SETPOINT_ACK.time_boot_ms)</field>
      <field type="float" name="phi_cmd" units="rad">Roll-angle command from then on</field>
      <field type="float" name="q_cmd" units="rad/s">Pitch-rate command from then on</field>
      <field type="uint8_t" name="adapt">1: adaptive laws run from then on; 0: baseline</field>
      <field type="uint8_t" name="link">Ground link that gave the command: 0 the SIL's own ground station, 1 the outside one</field>
      <field type="uint8_t" name="kind" enum="CRM_COMMAND_KIND">What gave it</field>
    </message>
    <message id="54002" name="CRM_SURFACES">
      <description>Surface commands of the flight code and positions reported by the servos.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Simulation time</field>
      <field type="float[3]" name="cmd" units="deg">Commanded deflection: elevator, aileron, rudder</field>
      <field type="float[3]" name="pos" units="deg">Servo-reported position: elevator, aileron, rudder</field>
    </message>
    <message id="54003" name="CRM_ADAPT">
      <description>State of the adaptive laws (eq. 45) per axis.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Simulation time</field>
      <field type="float" name="theta_norm_lon">Frobenius norm of Theta, longitudinal</field>
      <field type="float" name="theta_norm_lat">Frobenius norm of Theta, lateral</field>
      <field type="float" name="z_err_lon" units="rad/s">Tracking error z_cmd - z, longitudinal (pitch rate)</field>
      <field type="float" name="z_err_lat" units="rad">Tracking error z_cmd - z, lateral (roll angle)</field>
      <field type="uint8_t" name="adapt">1 while adaptation is enabled</field>
    </message>
    <message id="54004" name="CRM_STATUS">
      <description>Flight computer health: the faults declared now (flags), every per-reason counter of the bus, ground-link and sample checks, and the fault counters of the flight code. Sent every FCU_STATUS_DIV steps, at once when a fault is declared, and every FCU_STATUS_DIV sample periods while the sensors are lost.</description>
      <field type="uint32_t" name="time_boot_ms" units="ms">Simulation time</field>
      <field type="uint32_t" name="steps">Controller steps taken</field>
      <field type="uint32_t" name="can_rx">CAN frames received and accepted</field>
      <field type="uint32_t" name="can_tx">CAN frames sent</field>
      <field type="uint32_t" name="can_rejected">CAN frames rejected (unknown ID, length, checksum, counter, range)</field>
      <field type="uint32_t" name="gcs_rx">MAVLink messages received on the ground link this message is sent on (each ground link has its own gcs_* counters)</field>
      <field type="uint32_t" name="gcs_tx">MAVLink messages sent on the ground link this message is sent on, this one included</field>
      <field type="uint32_t" name="stale">Steps taken with a missing or invalid sensor sample</field>
      <field type="uint32_t" name="faults_lon">Fault count reported by the longitudinal flight code</field>
      <field type="uint32_t" name="faults_lat">Fault count reported by the lateral flight code</field>
      <field type="uint32_t" name="hil_rx">HIL messages received (separate-process mode; 0 in-process)</field>
      <field type="uint32_t" name="hil_tx">HIL messages sent, this one included when sent on the HIL link</field>
      <extensions/>
      <field type="uint32_t" name="flags" enum="CRM_STATUS_FLAGS" display="bitmask">Faults declared now</field>
      <field type="uint32_t" name="can_bad_id">CAN frames rejected: unknown identifier</field>
      <field type="uint32_t" name="can_bad_len">CAN frames rejected: wrong length</field>
      <field type="uint32_t" name="can_bad_crc">CAN frames rejected: checksum mismatch</field>
      <field type="uint32_t" name="can_repeated">CAN frames rejected: rolling counter repeated (stale data)</field>
      <field type="uint32_t" name="can_skipped">CAN frames accepted whose rolling counter jumped (frames lost upstream)</field>
      <field type="uint32_t" name="can_tx_dropped">Servo command frames not queued (transmit queue full)</field>
      <field type="uint32_t" name="gcs_dropped">Messages not queued on this ground link (transmit queue full)</field>
      <field type="uint32_t" name="gcs_bad_setpoint">CRM_SETPOINT rejected on this ground link (range or not finite)</field>
      <field type="uint32_t" name="gcs_parse_errors">This ground link's parse errors of the MAVLink parser (bad CRC or signature, bad length, incompatible flags)</field>
      <field type="uint32_t" name="time_stale">Samples refused: time stamp repeated, older, or less than one sample period after the last accepted one</field>
      <field type="uint32_t" name="time_gap">Sample periods skipped by the time stamps of accepted samples</field>
      <field type="uint32_t" name="sample_missed">Sample periods of the scheduler's time that passed without an accepted sample (watchdog)</field>
      <field type="uint32_t" name="sample_late">Accepted samples one sample period or more older than the scheduler's time</field>
      <field type="uint32_t" name="sensor_lost">Sensor-loss declarations (CRM_STATUS_SENSOR_LOST raised)</field>
      <field type="uint32_t" name="surf_fault_elev">Elevator tracking-fault declarations (CRM_STATUS_SURF_ELEV raised)</field>
      <field type="uint32_t" name="surf_fault_ail">Aileron tracking-fault declarations</field>
      <field type="uint32_t" name="surf_fault_rud">Rudder tracking-fault declarations</field>
      <field type="uint32_t" name="trim_refused">Axes whose flight code refused the configured trim</field>
      <field type="uint32_t" name="gcs_bad_command">Commands refused on this ground link: MAV_CMD_DO_SET_MODE or SET_MODE to a mode that cannot be set, disarm in flight, PARAM_SET (the parameters are read-only). Unsupported commands are answered MAV_RESULT_UNSUPPORTED and not counted.</field>
      <field type="uint32_t" name="gcs_kernel_dropped">Datagrams for this ground link that the receiving socket's kernel dropped (receive buffer full, a flood), as the FCU's scheduler reads it (SO_RXQ_OVFL)</field>
      <field type="uint8_t" name="link">The ground link whose gcs_* counters this message carries: 0 the SIL's own ground station, 1 the outside one</field>
      <field type="uint32_t" name="gcs_unsigned">Signing on (a key configured for the link): messages refused because they were not signed</field>
      <field type="uint32_t" name="gcs_bad_signature">Signing on: messages refused because they were signed with another key (or their signature was damaged)</field>
      <field type="uint32_t" name="gcs_replay">Signing on: messages refused for their time stamp: not newer than the last accepted one of their stream (system, component, link id), or, for a new stream, more than 60 s older than the link's own</field>
    </message>
  </messages>
</mavlink>
