"""Section 9 of `fwnav reproduce`: provenance (versions, device, data, step durations)."""

from __future__ import annotations

import platform
import sys
from typing import Any, Sequence

from fwnav.progress import StepRecord
from fwnav.report import Section, Table, Text
from fwnav.report import quantity as _q
from fwnav.reproduce.context import SECTION_TITLES, _Context


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for dist in ("fwnav", "numpy", "scipy", "magpylib", "numba", "matplotlib", "h5py"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "not installed"
    return out


def _provenance(ctx: _Context, started_utc: str) -> dict[str, Any]:
    dev = ctx.device
    return {
        "fwnav": _versions()["fwnav"],
        "generated_utc": started_utc,
        "device": str(dev.source) if dev is not None else "",
        "device_sections": dev.to_dict() if dev is not None else {},
        "data": ([str(p) for p in ctx.config.data_paths] if ctx.config.data_paths
                 else "bundled example set (synthetic, fwnav/data/example)"),
        "cache_dir": str(ctx.config.cache_dir) if ctx.config.cache_dir else "default",
        "versions": _versions(),
        "platform": platform.platform(),
        "command": " ".join(sys.argv) if sys.argv else "",
    }


def _provenance_section(prov: dict[str, Any], steps: Sequence[StepRecord], total_s: float) -> Section:
    rows = tuple((Text(f"provenance.package.{k}", "package", k), Text(f"provenance.version.{k}", f"{k} version", v))
                 for k, v in prov["versions"].items())
    dev_rows = []
    for sec, values in prov["device_sections"].items():
        for key, val in values.items():
            dev_rows.append((Text(f"provenance.device.{sec}.{key}.key", "device key", f"[{sec}] {key}"),
                             Text(f"provenance.device.{sec}.{key}.value", f"[{sec}] {key}", repr(val))))
    step_rows = tuple(
        (Text(f"provenance.steps.{i + 1}.name", "step", r.name),
         _q(f"provenance.steps.{i + 1}.duration_s", f"duration of: {r.name}", r.duration_s, "s", "computed", digits=2))
        for i, r in enumerate(steps)
    )
    return Section("provenance", SECTION_TITLES["provenance"], blocks=(
        ("Generated ", Text("provenance.generated_utc", "generation time (UTC)", prov["generated_utc"]),
         " from the device ", Text("provenance.device_file", "device source", prov["device"]),
         " and the data: ", Text("provenance.data", "measured data",
                                ", ".join(prov["data"]) if isinstance(prov["data"], list) else prov["data"]),
         " on ", Text("provenance.platform", "platform", prov["platform"]), ". Total run time ",
         _q("provenance.total_s", "wall-clock time of the whole run", total_s, "s", "computed", digits=3), "."),
        Table("prov-versions", ("Software versions.",), ("package", "version"), rows),
        Table("prov-device", ("Device description used.",), ("key", "value"), tuple(dev_rows)),
        Table("prov-steps", ("Duration of every step.",), ("step", "duration"), step_rows),
    ))
