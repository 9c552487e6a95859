"""A recording test double of ``xarm.wrapper.XArmAPI`` (xarm-python-sdk 1.18) for the xarm_driver tests.

There is no xArm in the build environment. :class:`RecordingXArmAPI` implements the subset of the
SDK that :mod:`causeway_ros.xarm_driver_core` calls, with the SDK's signatures, return shapes and
return codes (``xarm/x3/code.py``: 0 ok, 1 unclean controller error, 9 state not ready, -8 out of
range), and

* records every call — method, positional and keyword arguments, return value, wall and
  monotonic time — as one JSON object per line into the file named by the environment variable
  ``CAUSEWAY_XARM_DOUBLE_LOG`` (or the ``record_path`` keyword), and in ``self.calls``;
* simulates an arm that follows servo commands: ``set_servo_angle_j`` is only obeyed in servo
  mode (``set_mode(1)``) with motion enabled and the state set to 0, as on the real controller;
  a target takes effect ``latency_s`` after it is sent and the joints follow it as a first-order
  lag with time constant ``lag_s`` (keywords, or the environment variables
  ``CAUSEWAY_XARM_DOUBLE_LATENCY_S`` / ``CAUSEWAY_XARM_DOUBLE_LAG_S``; defaults 8 ms and 30 ms), so a
  test sees tracking error. As the SDK does, ``get_servo_angle()`` reports the *targets*
  (the controller's commanded joints) unless ``is_real=True``; ``get_joint_states(num=...)`` reports
  the measured positions, velocities (and efforts, zero here); ``version_number`` is the firmware
  (``firmware`` keyword, default (2, 6, 0));
* simulates the xArm Gripper: ``set_gripper_position`` sets a target in pulses (850 open, 0
  closed), and the measured position moves toward it at ``GRIPPER_PULSES_PER_S``;
* accepts injected faults from a JSON control file named by ``CAUSEWAY_XARM_DOUBLE_CONTROL``
  (re-read whenever its mtime changes), so a test in another process can break the "arm":

  ``{"error_code": 31}``   controller error: state 4, registered error/warn callbacks fire with
                           ``{"error_code": 31, "warn_code": 0}``, move commands return 1;
  ``{"warn_code": 10}``    controller warning only (callbacks fire; commands still work);
  ``{"raise_on": "set_servo_angle_j"}``  that method raises ``ConnectionError`` (a dropped link);
  ``{"return_codes": {"get_servo_angle": 3}}``  that method returns the code (3 = reply timeout);
  ``{"stall": true}``      the joints stop following the targets (a blocked arm): tracking error.

Time is ``time.monotonic()`` unless the ``clock`` keyword gives another (tests drive both the
driver core and the double from one fake clock).
"""

from __future__ import annotations

import functools
import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Any, Callable

LOG_ENV = "CAUSEWAY_XARM_DOUBLE_LOG"
CONTROL_ENV = "CAUSEWAY_XARM_DOUBLE_CONTROL"
INITIAL_ENV = "CAUSEWAY_XARM_DOUBLE_INITIAL"  # comma-separated 6 joint angles, rad
LAG_ENV = "CAUSEWAY_XARM_DOUBLE_LAG_S"
LATENCY_ENV = "CAUSEWAY_XARM_DOUBLE_LATENCY_S"
DEFAULT_LAG_S = 0.03
DEFAULT_LATENCY_S = 0.008

GRIPPER_OPEN_PULSE = 850.0
GRIPPER_PULSES_PER_S = 2000.0
# Codes from xarm/x3/code.py (APIState) and xarm/core/config/x_config.py (UxbusState).
CODE_OK, CODE_HAS_ERROR, CODE_NOT_READY, CODE_OUT_OF_RANGE, CODE_NOT_CONNECTED = 0, 1, 9, -8, -1
# xArm 6 joint ranges the SDK checks in set_servo_angle_j (check_joint_limit=True), rad.
XARM6_RANGES = (
    (-2 * math.pi, 2 * math.pi), (-2.059, 2.0944), (-3.927, 0.19198),
    (-2 * math.pi, 2 * math.pi), (-1.69297, math.pi), (-2 * math.pi, 2 * math.pi),
)


def _jsonable(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if hasattr(value, "tolist"):
        return value.tolist()
    if callable(value):
        return f"<callable {getattr(value, '__name__', type(value).__name__)}>"
    return repr(value)


def _recorded(method: Callable) -> Callable:
    @functools.wraps(method)
    def wrapper(self: "RecordingXArmAPI", *args: Any, **kwargs: Any) -> Any:
        with self._lock:
            self._poll_control()
            t_wall, t_mono = time.time(), self._clock()
            self._advance_arm()
            if self._control.get("raise_on") == method.__name__:
                self._record(method.__name__, args, kwargs, "raised ConnectionError", t_wall, t_mono)
                raise ConnectionError(f"RecordingXArmAPI: injected failure of {method.__name__}")
            injected = self._control.get("return_codes", {}).get(method.__name__)
            if injected is not None:
                ret = (int(injected), None) if method.__name__.startswith("get_") else int(injected)
            else:
                ret = method(self, *args, **kwargs)
            self._record(method.__name__, args, kwargs, ret, t_wall, t_mono)
            return ret

    return wrapper


class RecordingXArmAPI:
    """Stand-in for ``xarm.wrapper.XArmAPI(port, is_radian=False, do_not_open=False, **kwargs)``."""

    def __init__(self, port: str | None = None, is_radian: bool = False, do_not_open: bool = False, **kwargs: Any):
        self._lock = threading.RLock()
        self._clock: Callable[[], float] = kwargs.pop("clock", None) or time.monotonic
        self.lag_s = float(kwargs.pop("lag_s", os.environ.get(LAG_ENV, DEFAULT_LAG_S)))
        self.latency_s = float(kwargs.pop("latency_s", os.environ.get(LATENCY_ENV, DEFAULT_LATENCY_S)))
        if not (self.lag_s >= 0 and self.latency_s >= 0):
            raise ValueError(f"lag_s and latency_s must be >= 0, got {self.lag_s}, {self.latency_s}")
        self._firmware = tuple(kwargs.pop("firmware", (2, 6, 0)))
        self.calls: list[dict[str, Any]] = []
        path = kwargs.pop("record_path", None) or os.environ.get(LOG_ENV)
        self._log = open(path, "a", buffering=1) if path else None
        self._control_path = Path(os.environ[CONTROL_ENV]) if os.environ.get(CONTROL_ENV) else None
        self._control_mtime: float | None = None
        self._control: dict[str, Any] = {}
        self.port = port
        self.default_is_radian = bool(is_radian)
        self._connected = False
        self._mode = 0
        self._state = 4  # stopped until set_state(0)
        self._motion_enabled = False
        self._error_code = 0
        self._warn_code = 0
        self._callbacks: list[Callable[[dict], None]] = []
        initial = os.environ.get(INITIAL_ENV)
        if initial:
            angles = [float(v) for v in initial.split(",")]
            if len(angles) != 6:
                raise ValueError(f"{INITIAL_ENV} needs 6 comma-separated angles (rad), got {initial!r}")
        else:
            angles = [0.0, -0.63153, -0.83315, 0.0, 1.46468, 0.0]  # hardware_config robot.yaml home
        self._angles = angles + [0.0]  # measured joints; the SDK always reports 7 values
        self._velocity = [0.0] * 7  # measured joint velocities
        self._targets = list(self._angles)  # the last servo target accepted (what get_joint_pos reports)
        self._effective = list(self._angles)  # the target the joints follow now (after the latency)
        self._pending: list[tuple[float, list[float]]] = []  # (when it takes effect, target)
        self._arm_t = self._clock()
        self._gripper_enabled = False
        self._gripper_mode: int | None = None
        self._gripper_pos = GRIPPER_OPEN_PULSE
        self._gripper_target = GRIPPER_OPEN_PULSE
        self._gripper_t = self._clock()
        self._record("__init__", (port,), {"is_radian": is_radian, "do_not_open": do_not_open, **kwargs}, None,
                     time.time(), self._clock())
        if not do_not_open:
            if not port:
                raise ValueError("RecordingXArmAPI: port (robot IP) is required unless do_not_open=True")
            self.connect()

    # ------------------------------------------------------------------ recording / control

    def _record(self, name: str, args: tuple, kwargs: dict, ret: Any, t_wall: float, t_mono: float) -> None:
        entry = {"t": t_wall, "mono": t_mono, "method": name, "args": _jsonable(list(args)),
                 "kwargs": _jsonable(kwargs), "ret": _jsonable(ret)}
        self.calls.append(entry)
        if self._log is not None:
            self._log.write(json.dumps(entry) + "\n")

    def _poll_control(self) -> None:
        if self._control_path is None:
            return
        try:
            mtime = self._control_path.stat().st_mtime_ns
        except FileNotFoundError:
            return
        if mtime == self._control_mtime:
            return
        self._control_mtime = mtime
        try:
            control = json.loads(self._control_path.read_text() or "{}")
        except json.JSONDecodeError:
            return  # half-written; read again on the next call
        self._control = control
        err = int(control.get("error_code", self._error_code))
        warn = int(control.get("warn_code", self._warn_code))
        if (err, warn) != (self._error_code, self._warn_code):
            self._error_code, self._warn_code = err, warn
            if err:
                self._state = 4
            for cb in list(self._callbacks):
                cb({"error_code": err, "warn_code": warn})

    # ------------------------------------------------------------------ properties (as the SDK's)

    @property
    def connected(self) -> bool:
        return self._connected

    @property
    def error_code(self) -> int:
        return self._error_code

    @property
    def warn_code(self) -> int:
        return self._warn_code

    @property
    def mode(self) -> int:
        return self._mode

    @property
    def state(self) -> int:
        return self._state

    @property
    def version_number(self) -> tuple[int, int, int]:
        return self._firmware

    # ------------------------------------------------------------------ the simulated arm

    def _integrate(self, target: list[float], h: float) -> None:
        """Follow ``target`` for ``h`` s: first-order lag, exact over the interval."""
        if h <= 0:
            return
        if self._control.get("stall"):  # blocked: the joints do not move
            self._velocity = [0.0] * 7
            return
        if self.lag_s == 0:
            self._velocity = [(u - q) / h for u, q in zip(target, self._angles)]
            self._angles = list(target)
            return
        decay = math.exp(-h / self.lag_s)
        self._angles = [u + (q - u) * decay for u, q in zip(target, self._angles)]
        self._velocity = [(u - q) / self.lag_s for u, q in zip(target, self._angles)]

    def _advance_arm(self) -> None:
        now = self._clock()
        t = self._arm_t
        if now <= t:
            return
        while self._pending and self._pending[0][0] <= now:
            t_eff, target = self._pending.pop(0)
            self._integrate(self._effective, t_eff - t)
            t = max(t, t_eff)
            self._effective = target
        self._integrate(self._effective, now - t)
        self._arm_t = now

    # ------------------------------------------------------------------ connection and state

    @_recorded
    def connect(self, port=None, baudrate=None, timeout=None, axis=None, **kwargs):
        self.port = port or self.port
        self._connected = True

    @_recorded
    def disconnect(self):
        self._connected = False
        if self._log is not None:
            self._log.flush()

    @_recorded
    def clean_error(self):
        self._error_code = 0
        return CODE_OK if self._connected else CODE_NOT_CONNECTED

    @_recorded
    def clean_warn(self):
        self._warn_code = 0
        return CODE_OK if self._connected else CODE_NOT_CONNECTED

    @_recorded
    def get_err_warn_code(self, show=False, lang="en"):
        return CODE_OK, [self._error_code, self._warn_code]

    @_recorded
    def motion_enable(self, enable=True, servo_id=None):
        self._motion_enabled = bool(enable)
        return CODE_OK if self._connected else CODE_NOT_CONNECTED

    @_recorded
    def set_mode(self, mode=0, detection_param=0):
        self._mode = int(mode)
        return CODE_OK if self._connected else CODE_NOT_CONNECTED

    @_recorded
    def set_state(self, state=0):
        if not self._connected:
            return CODE_NOT_CONNECTED
        if int(state) == 0 and (self._error_code or not self._motion_enabled):
            self._state = 4  # the controller refuses to leave the stop state
        else:
            self._state = 2 if int(state) == 0 else int(state)  # 2: ready (no motion yet)
        return CODE_OK

    @_recorded
    def get_state(self):
        return (CODE_OK, self._state) if self._connected else (CODE_NOT_CONNECTED, None)

    def register_error_warn_changed_callback(self, callback=None):
        with self._lock:
            self._record("register_error_warn_changed_callback", (callback,), {}, True, time.time(), self._clock())
            if callback is not None and callback not in self._callbacks:
                self._callbacks.append(callback)
            return True

    def release_error_warn_changed_callback(self, callback=None):
        with self._lock:
            self._record("release_error_warn_changed_callback", (callback,), {}, True, time.time(), self._clock())
            if callback in self._callbacks:
                self._callbacks.remove(callback)
            return True

    # ------------------------------------------------------------------ arm

    @_recorded
    def set_servo_angle_j(self, angles, speed=None, mvacc=None, mvtime=None, is_radian=None, **kwargs):
        if not self._connected:
            return CODE_NOT_CONNECTED
        if self._error_code:
            return CODE_HAS_ERROR
        if self._mode != 1 or self._state not in (1, 2) or not self._motion_enabled:
            return CODE_NOT_READY
        radian = self.default_is_radian if is_radian is None else bool(is_radian)
        values = [float(a) if radian else math.radians(float(a)) for a in angles]
        if len(values) < 6:
            return CODE_OUT_OF_RANGE
        for v, (lo, hi) in zip(values[:6], XARM6_RANGES):
            if not (lo <= v <= hi):
                return CODE_OUT_OF_RANGE
        self._targets = values[:6] + [0.0]
        self._pending.append((self._clock() + self.latency_s, list(self._targets)))
        self._state = 1
        return CODE_OK

    @_recorded
    def get_servo_angle(self, servo_id=None, is_radian=None, is_real=False):
        """As the SDK: the controller's target joints (get_joint_pos), the measured ones with is_real."""
        if not self._connected:
            return CODE_NOT_CONNECTED, None
        radian = self.default_is_radian if is_radian is None else bool(is_radian)
        source = self._angles if (is_real and self._firmware >= (1, 9, 110)) else self._targets
        out = [round(a if radian else math.degrees(a), 6) for a in source]
        if servo_id is None or servo_id == 8:
            return CODE_OK, out
        return CODE_OK, out[servo_id - 1]

    @_recorded
    def get_joint_states(self, is_radian=None, num=3):
        """(code, [positions, velocities, efforts][:num]) measured; firmware >= 1.9.0 (else code 4: no such command)."""
        if not self._connected:
            return CODE_NOT_CONNECTED, None
        if self._firmware < (1, 9, 0):
            return 4, None  # the controller does not know the command
        radian = self.default_is_radian if is_radian is None else bool(is_radian)
        conv = (lambda a: a) if radian else math.degrees
        out = [[round(conv(a), 6) for a in self._angles], [round(conv(v), 6) for v in self._velocity], [0.0] * 7]
        return CODE_OK, out[:max(1, min(3, int(num) & 0x0F))]

    # ------------------------------------------------------------------ gripper (xArm Gripper, pulses)

    def _advance_gripper(self) -> None:
        now = self._clock()
        step = GRIPPER_PULSES_PER_S * (now - self._gripper_t)
        self._gripper_t = now
        delta = self._gripper_target - self._gripper_pos
        self._gripper_pos += max(-step, min(step, delta))

    @_recorded
    def set_gripper_enable(self, enable, **kwargs):
        self._gripper_enabled = bool(enable)
        return CODE_OK

    @_recorded
    def set_gripper_mode(self, mode, **kwargs):
        self._gripper_mode = int(mode)
        return CODE_OK

    @_recorded
    def set_gripper_speed(self, speed, **kwargs):
        return CODE_OK

    @_recorded
    def set_gripper_position(self, pos, wait=False, speed=None, auto_enable=False, timeout=None, **kwargs):
        if not (self._gripper_enabled or auto_enable) or self._gripper_mode != 0:
            return CODE_NOT_READY
        self._advance_gripper()
        self._gripper_target = max(-10.0, min(GRIPPER_OPEN_PULSE, float(pos)))
        return CODE_OK

    @_recorded
    def get_gripper_position(self, **kwargs):
        self._advance_gripper()
        return CODE_OK, round(self._gripper_pos, 1)

    @_recorded
    def get_gripper_err_code(self, **kwargs):
        return CODE_OK, 0
