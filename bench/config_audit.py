"""Dead knobs of the matcher's configuration: is every field of ``MatchConfig`` read, and every entry of the
kernels' ``KernelParams`` read by a kernel?

A field counts as read when ``.<field>`` appears in a navpdr module other than ``matching/config.py``, or as
``self.<field>`` in ``config.py`` outside its declaration (a part's ``kernel()``, ``MatchConfig.for_run``);
a kernel parameter when ``.<name>`` appears in ``matching/_kernels.py`` or ``matching/_rb_kernels.py``. A
textual check (it cannot see ``getattr`` by name), so an unread field is a candidate to look at, not proof.

Run: ``python -m bench.config_audit`` (exit status 1 when something is unread).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    from navpdr.matching import MatchConfig, _kernels

    sources = {p: p.read_text(encoding="utf-8") for p in (ROOT / "navpdr").rglob("*.py")}
    config_py = ROOT / "navpdr" / "matching" / "config.py"
    kernel_files = [ROOT / "navpdr" / "matching" / n for n in ("_kernels.py", "_rb_kernels.py")]
    kernels = "".join(sources[p] for p in kernel_files if p in sources)  # _rb_kernels.py: on branches that have it
    unread: list[str] = []
    via_part = 0
    fields = MatchConfig().flat()
    for name in fields:
        elsewhere = sum(len(re.findall(rf"\.{name}\b", s)) for p, s in sources.items() if p != config_py)
        in_part = len(re.findall(rf"self\.{name}\b", sources[config_py]))
        if elsewhere == 0 and in_part == 0:
            unread.append(f"MatchConfig field {name}")
        via_part += elsewhere == 0 and in_part > 0
    params = _kernels.KernelParams._fields
    unread += [f"KernelParams.{n}" for n in params if not re.search(rf"\.{n}\b", kernels)]
    print(f"MatchConfig: {len(fields)} fields, {len(fields) - via_part} read outside config.py, {via_part} only by "
          f"their part (kernel(), for_run); KernelParams: {len(params)} entries")  # fmt: skip
    for u in unread:
        print(f"unread: {u}")
    print("unread: none" if not unread else f"{len(unread)} unread")
    return 1 if unread else 0


if __name__ == "__main__":
    sys.exit(main())
