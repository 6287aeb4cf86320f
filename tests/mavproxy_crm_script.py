"""A MAVProxy module for the tests: what a user would type at MAVProxy's prompt, each step once the answer to
the one before has come (MAVProxy runs headless, --non-interactive, so nobody types).

Loaded with ``--load-module=mavproxy_crm_script`` (this folder on PYTHONPATH). The steps come from the
environment: CRM_SCRIPT_PHI_RAD (the roll set-point), CRM_SCRIPT_MODE (the custom mode to set); with
CRM_SCRIPT_PARAMS_ONLY=1 the session ends once the parameters are in. With CRM_SCRIPT_SIGNING=PASSPHRASE the
first thing typed once the vehicle is seen is `signing key PASSPHRASE` (MAVLink 2 signing, the key kept in
MAVProxy only), or with CRM_SCRIPT_SIGNING_COMMAND=setup `signing setup PASSPHRASE` (which also sends the key to
the vehicle in a SETUP_SIGNING); with CRM_SCRIPT_UNSIGNED=1 (a station without the vehicle's key) the fetch, the set-point and the
mode command are all typed at once, and every PARAM_VALUE, CRM_SETPOINT_ACK and COMMAND_ACK that still comes is
printed. Each step and what answered it is printed
as a line starting with "crm-script:"; the parameters' line gives the seconds from `param fetch` to the last
of them.
"""

import os
import time

from MAVProxy.modules.lib import mp_module


class CrmScript(mp_module.MPModule):
    def __init__(self, mpstate):
        super().__init__(mpstate, "crm_script", "scripted ground-station session for the tests")
        self.params_only = os.environ.get("CRM_SCRIPT_PARAMS_ONLY") == "1"
        self.phi = 0.0 if self.params_only else float(os.environ["CRM_SCRIPT_PHI_RAD"])
        self.mode = 0 if self.params_only else int(os.environ["CRM_SCRIPT_MODE"])
        self.passphrase = os.environ.get("CRM_SCRIPT_SIGNING")
        self.signing_command = os.environ.get("CRM_SCRIPT_SIGNING_COMMAND", "key")
        self.unsigned = os.environ.get("CRM_SCRIPT_UNSIGNED") == "1"
        self.t_fetch = None
        self.step = "wait-vehicle"
        self.params: dict[int, str] = {}
        self.count = None

    def say(self, text):
        print(f"crm-script: {text}", flush=True)

    def mavlink_packet(self, m):
        t = m.get_type()
        if self.unsigned and self.step != "wait-vehicle":
            if t in ("PARAM_VALUE", "CRM_SETPOINT_ACK", "COMMAND_ACK"):
                self.say(f"got {t}")
            return
        if self.step == "wait-vehicle" and t == "HEARTBEAT" and m.get_srcSystem() == 1:
            self.say(f"vehicle custom_mode {m.custom_mode}")
            if self.unsigned:
                self.step = "refused"
                for line in ("param fetch", f"message CRM_SETPOINT 1 1 77 {self.phi!r} 0.0 1", f"mode {self.mode}"):
                    self.mpstate.functions.process_stdin(line)
                self.say("commands sent")
                return
            if self.passphrase is not None:
                self.mpstate.functions.process_stdin(f"signing {self.signing_command} {self.passphrase}")
                self.say(f"signing {self.signing_command} set")
            self.step = "params"
            self.t_fetch = time.monotonic()
            self.mpstate.functions.process_stdin("param fetch")
        elif self.step == "params" and t == "PARAM_VALUE":
            self.count = m.param_count
            self.params[m.param_index] = m.param_id
            if len(self.params) == self.count:
                self.say(f"params {self.count} in {time.monotonic() - self.t_fetch:.3f} s")
                if self.params_only:
                    self.step = "finished"
                    return
                self.step = "setpoint"
                self.mpstate.functions.process_stdin(f"message CRM_SETPOINT 1 1 77 {self.phi!r} 0.0 1")
        elif self.step == "setpoint" and t == "CRM_SETPOINT_ACK" and m.seq == 77:
            self.say(f"setpoint ack result {m.result} time_boot_ms {m.time_boot_ms}")
            self.step = "mode"
            self.mpstate.functions.process_stdin(f"mode {self.mode}")
        elif self.step == "mode" and t == "COMMAND_ACK" and m.command == 176:
            self.say(f"mode ack result {m.result}")
            self.step = "done"
        elif self.step == "done" and t == "HEARTBEAT" and m.get_srcSystem() == 1:
            self.say(f"vehicle custom_mode {m.custom_mode}")
            self.step = "finished"


def init(mpstate):
    return CrmScript(mpstate)
