"""``check``: connect to every rig device and print a health table. Nothing moves.

    python -m diffusivegrain.rig.check              # devices from params.yaml rig.real
    python -m diffusivegrain.rig.check --emulate    # the same params against emulated servos, gantry
                                                    # (stock GRBL 1.1h) and camera behind ptys

Exit status 0 when every device is healthy, 1 otherwise. Missing devices are named with their port.
"""
from __future__ import annotations

import sys

from .errors import DeviceError
from .grbl import GrblClient
from .legs import LegSetConfig
from .lss import LSSBus
from .real_rig import RealRigConfig, real_rig_config_from_params
from .realsense import RealSenseCamera
from .transport import SerialLike


def _rows(config: RealRigConfig, transports: dict[str, SerialLike]) -> list[tuple[str, str, str, str]]:
    rows: list[tuple[str, str, str, str]] = []
    cam = RealSenseCamera(config.camera)
    try:
        cam.connect()
        f = cam.read()
        i = cam.info
        rows.append(("camera", cam.port, "OK", f"{i.name} serial {i.serial} fw {i.firmware}, {i.width}x{i.height}, "
                                              f"scale {i.depth_scale_m * 1000:.3f} mm, frame #{f.frame_number}"))
    except Exception as e:  # noqa: BLE001 - report, don't stop
        rows.append(("camera", cam.port, "MISSING" if "cannot start" in str(e) or "not found" in str(e) else "FAULT",
                     getattr(e, "detail", str(e))))
    finally:
        cam.disconnect()
    for label, section in (("manipulator", config.manipulator), ("robot", config.robot)):
        if section is None:
            continue
        legs = LegSetConfig(bus=section.bus, legs=section.legs).legs
        bus = LSSBus(section.bus, transport=transports.get(f"{label}.bus"))
        try:
            bus.open()
        except DeviceError as e:
            rows.append((f"{label} legs", bus.port, "MISSING", e.detail))
        else:
            try:
                for name, leg in legs.items():
                    h = bus.health(leg.servo_id)
                    state = "OK" if h.ok else ("MISSING" if "no reply" in h.error else "FAULT")
                    detail = (f"status {h.status}" + (f" ({h.safe_mode_reason})" if h.safe_mode_reason else "")
                              + (f", {h.voltage_v:.2f} V" if h.voltage_v is not None else "")
                              + (f", {h.temperature_c:.1f} C" if h.temperature_c is not None else "")
                              + (f", {h.model} fw {h.firmware}" if h.model else "")
                              + (f"; {h.error}" if h.error else ""))
                    rows.append((f"{label} {name} (id {leg.servo_id})", bus.port, state, detail))
            finally:
                bus.close()
        if label == "manipulator":
            g = GrblClient(section.gantry, transport=transports.get("manipulator.gantry"))
            try:
                g.open()
                st = g.status()
                state = "OK" if st.state in ("Idle", "Alarm") and g.alarm in (None,) else "FAULT"
                note = " (needs homing)" if st.state == "Alarm" else ""
                space = (f", machine space X {-g.settings[130]:.0f}..0 Y {-g.settings[131]:.0f}..0 mm, "
                         f"max rate {g.settings[110]:.0f}/{g.settings[111]:.0f} mm/min"
                         if all(k in g.settings for k in (110, 111, 130, 131)) else "")
                rows.append(("gantry", g.port, state, f"{g.version} state {st.state}{note}, "
                                                      f"MPos {st.mpos[0]:.3f},{st.mpos[1]:.3f} mm{space}"))
            except DeviceError as e:
                rows.append(("gantry", g.port, "MISSING" if "cannot open" in e.detail or "banner" in e.detail
                             else "FAULT", e.detail))
            finally:
                g.close()
    return rows


def format_table(rows: list[tuple[str, str, str, str]]) -> str:
    head = ("device", "port", "state", "details")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(3)]
    line = lambda r: "  ".join(c.ljust(w) for c, w in zip(r[:3], widths)) + "  " + r[3]  # noqa: E731
    return "\n".join([line(head), "  ".join("-" * w for w in widths) + "  " + "-" * 7, *map(line, rows)])


def run_check(rig_config: RealRigConfig | dict, transports: dict[str, SerialLike] | None = None) -> str:
    """Health table of every configured device (a ``RealRigConfig`` or the ``rig.real`` params mapping)."""
    cfg = rig_config if isinstance(rig_config, RealRigConfig) else real_rig_config_from_params(rig_config)
    rows = _rows(cfg, transports or {})
    bad = [r[0] for r in rows if r[2] != "OK"]
    summary = "all devices OK" if not bad else f"NOT READY: {', '.join(bad)}"
    return format_table(rows) + "\n" + summary


def main(argv: list[str] | None = None) -> int:
    from ..utils.stage import stage_parser

    ap = stage_parser(__doc__.splitlines()[0], prog="python -m diffusivegrain.rig.check")
    ap.add_argument("--emulate", action="store_true", help="check emulated devices behind ptys")
    args = ap.parse_args(argv)
    from ..config import load_params

    params = load_params(args.params)
    section = (params.get("rig") or {}).get("real")
    if section is None:
        print(f"{args.params}: no rig.real section (see diffusivegrain/rig/real_rig.py)", file=sys.stderr)
        return 2
    if args.emulate:
        from .emulators.bench import EmulatedBench

        with EmulatedBench.for_params(section, pty=True) as bench:
            bench.boot()
            cfg = bench.params_config(section)
            print(f"emulated devices: {', '.join(f'{k} on {b.port}' for k, b in bench.bridges.items())}, "
                  f"camera {bench.db3.name}")
            table = run_check(cfg)
    else:
        table = run_check(section)
    print(table)
    return 0 if table.endswith("all devices OK") else 1


if __name__ == "__main__":
    from ..utils.stage import run_stage

    sys.exit(run_stage("check", main))
