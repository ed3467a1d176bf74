"""Fetch roslibjs (npm ``roslib`` 1.4.1, BSD-2-Clause) for the browser test of ``/rosbridge``:
the tarball from the npm registry, checked against the registry's sha512 integrity, and only
``build/roslib.min.js`` kept, in ``.cache/roslib/``. Idempotent; no npm needed."""

from __future__ import annotations

import base64
import hashlib
import io
import json
import sys
import tarfile
import urllib.request
from pathlib import Path

VERSION = "1.4.1"
OUT = Path(__file__).resolve().parent.parent / ".cache" / "roslib" / f"roslib-{VERSION}.min.js"


def main() -> int:
    if OUT.is_file():
        return 0
    with urllib.request.urlopen(f"https://registry.npmjs.org/roslib/{VERSION}", timeout=60) as r:
        dist = json.load(r)["dist"]
    with urllib.request.urlopen(dist["tarball"], timeout=120) as r:
        data = r.read()
    algo, _, want = dist["integrity"].partition("-")
    got = base64.b64encode(hashlib.new(algo, data).digest()).decode()
    if got != want:
        print(f"roslib {VERSION}: integrity mismatch ({algo})", file=sys.stderr)
        return 1
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        member = tar.extractfile("package/build/roslib.min.js")
        assert member is not None
        OUT.parent.mkdir(parents=True, exist_ok=True)
        OUT.write_bytes(member.read())
    print(f"fetched roslib {VERSION} -> {OUT}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
