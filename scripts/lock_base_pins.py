"""Give every pin with extras in a uv-compiled lock a twin without them:  usage: lock_base_pins.py LOCK

`uv pip compile --no-strip-extras` writes `urllib3[socks]==2.8.0` once, for selenium's `urllib3[socks]`
and requests' plain `urllib3` alike. pip 23.2 (Python 3.11's ensurepip) in --require-hashes mode
takes a pin to satisfy only a requirement with the same extras, and stops a fresh install at the
other one ("all requirements must have their versions pinned with =="); with uv's default, which
strips extras, it stops at `urllib3[socks]`. pip 26.3 installs either form. With both pins,
each carrying the same hashes, every pip installs the lock. Rewrites LOCK in place; running it again
changes nothing."""

import re
import sys
from pathlib import Path

PIN = re.compile(r"^([A-Za-z0-9_.\-]+)\[[^\]]*\](==\S+) \\$")
NOTE = "    # the same pin without extras, for pip 23 in --require-hashes mode (scripts/lock_base_pins.py)"


def entries(lines: list[str]) -> list[list[str]]:
    """The lock's lines in blocks: a block opens at each line that starts in column 0."""
    blocks: list[list[str]] = []
    for line in lines:
        if not line.startswith(" ") or not blocks:
            blocks.append([line])
        else:
            blocks[-1].append(line)
    return blocks


def with_base_pins(text: str) -> str:
    blocks = entries(text.splitlines())
    plain = {b[0].split(" ")[0] for b in blocks if re.match(r"^[A-Za-z0-9_.\-]+==", b[0])}
    out: list[str] = []
    for block in blocks:
        out.extend(block)
        m = PIN.match(block[0])
        if m and f"{m.group(1)}{m.group(2)}" not in plain:
            hashes = [line for line in block[1:] if line.lstrip().startswith("--hash=")]
            hashes[-1] = hashes[-1].removesuffix(" \\")
            out.extend([f"{m.group(1)}{m.group(2)} \\", *hashes, NOTE])
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    path = Path(sys.argv[1])
    path.write_text(with_base_pins(path.read_text()))
