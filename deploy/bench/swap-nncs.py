#!/usr/bin/env python3
"""Screen an NNCS without retraining the planner: a scratch copy of policy
set SET whose NNCS tensors are those of NNCS_DIR (a `halo train --task
waypoint` output), written to OUT with its weights hash updated.

Usage: deploy/bench/swap-nncs.py SET_DIR NNCS_DIR OUT_DIR
then:  halo eval --policy OUT_DIR --task inspection-multi ...

For screening only (BENCHMARKS.md, "Without the RTA"): the planner in OUT
was trained on SET's own NNCS, and the manifest's training record still
names SET's. Never point it at models/; ship a set by retraining it.
"""
import hashlib
import json
import os
import shutil
import struct
import sys


def read(path):
    """A safetensors file: its JSON header and its data bytes."""
    with open(path, "rb") as f:
        b = f.read()
    n = struct.unpack("<Q", b[:8])[0]
    return json.loads(b[8 : 8 + n]), b[8 + n :]


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    set_dir, nncs_dir, out = sys.argv[1:4]
    if os.path.abspath(out).split(os.sep)[-2:-1] == ["models"]:
        sys.exit("refusing to write into models/")
    shutil.rmtree(out, ignore_errors=True)
    shutil.copytree(set_dir, out)
    hs, ds = read(os.path.join(set_dir, "weights.safetensors"))
    hn, dn = read(os.path.join(nncs_dir, "weights.safetensors"))
    tensors = {}
    for k, v in hs.items():
        if k == "__metadata__":
            continue
        h, d = (hn, dn) if k.startswith("nncs.") else (hs, ds)
        if k not in h or h[k]["shape"] != v["shape"]:
            sys.exit(f"{nncs_dir} has no tensor {k} of shape {v['shape']}")
        a, b = h[k]["data_offsets"]
        tensors[k] = (h[k]["dtype"], h[k]["shape"], d[a:b])
    header = {"__metadata__": hs.get("__metadata__", {})}
    blob = b""
    for k in sorted(tensors):
        dtype, shape, data = tensors[k]
        header[k] = {"dtype": dtype, "shape": shape, "data_offsets": [len(blob), len(blob) + len(data)]}
        blob += data
    hj = json.dumps(header, separators=(",", ":")).encode()
    hj += b" " * ((8 - len(hj) % 8) % 8)
    file = struct.pack("<Q", len(hj)) + hj + blob
    with open(os.path.join(out, "weights.safetensors"), "wb") as f:
        f.write(file)
    mpath = os.path.join(out, "manifest.json")
    with open(mpath) as f:
        m = json.load(f)
    m["weights_sha256"] = hashlib.sha256(file).hexdigest()
    m["name"] = os.path.basename(os.path.normpath(out))
    with open(mpath, "w") as f:
        json.dump(m, f, indent=2)


if __name__ == "__main__":
    main()
