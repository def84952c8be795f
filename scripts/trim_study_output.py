#!/usr/bin/env python3
"""Trims a `glmm_two_blocks` output folder to a small stimulus fixture (standard library only).

    python3 scripts/trim_study_output.py SRC DST --algorithms VAE,G-VAE,GLMM --rollouts 16

Keeps, for each named algorithm, its first N rollouts: `rollouts.json` (those records, unchanged),
`replays.safetensors` (their frames, unchanged bytes, the metadata's algorithms reduced) and
`summary.json` (`config`, `seed`, the posterior measure's calibration and, per algorithm, the Eq. 8
and posterior scores of the kept successful rollouts, in rollout order). The watch-predict and busch-web tests read the result as a
study output folder.
"""

import argparse
import json
import os
import struct


def read_safetensors(path):
    b = open(path, "rb").read()
    (n,) = struct.unpack("<Q", b[:8])
    header = json.loads(b[8:8 + n])
    data = b[8 + n:]
    meta = header.pop("__metadata__", {})
    tensors = {k: (v["dtype"], v["shape"], data[v["data_offsets"][0]:v["data_offsets"][1]])
               for k, v in header.items()}
    return meta, tensors


def write_safetensors(path, meta, tensors):
    header, blobs, off = {"__metadata__": meta}, [], 0
    for k in sorted(tensors):
        dtype, shape, raw = tensors[k]
        header[k] = {"dtype": dtype, "shape": shape, "data_offsets": [off, off + len(raw)]}
        blobs.append(raw)
        off += len(raw)
    h = json.dumps(header, separators=(",", ":")).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(h)) + h + b"".join(blobs))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--algorithms", default="VAE,G-VAE,GLMM")
    ap.add_argument("--rollouts", type=int, default=16)
    a = ap.parse_args()
    keep = a.algorithms.split(",")
    os.makedirs(a.dst, exist_ok=True)
    rollouts = json.load(open(os.path.join(a.src, "rollouts.json")))
    summary = json.load(open(os.path.join(a.src, "summary.json")))
    meta, tensors = read_safetensors(os.path.join(a.src, "replays.safetensors"))
    rmeta = json.loads(meta["legible_replays"])
    prefix = {name: p for p, name in rmeta["algorithms"]}
    out_r, out_alg, out_t, out_names = [], {}, {}, []
    for rec in rollouts:
        if rec["name"] not in keep:
            continue
        rs = rec["rollouts"][: a.rollouts]
        out_r.append({"name": rec["name"], "rollouts": rs})
        n_succ_all = [r["success"] for r in rec["rollouts"]]
        n_keep_succ = sum(n_succ_all[: a.rollouts])
        s = summary["algorithms"][rec["name"]]
        out_alg[rec["name"]] = {
            "name": rec["name"],
            "legibility": s["legibility"][:n_keep_succ],
            "posterior_legibility": s["posterior_legibility"][:n_keep_succ],
        }
        p = prefix[rec["name"]]
        _, oshape, oraw = tensors[p + "/offsets"]
        offs = struct.unpack("<%dq" % oshape[0], oraw)[: a.rollouts + 1]
        fdtype, fshape, fraw = tensors[p + "/frames"]
        w = fshape[1]
        out_t[p + "/frames"] = (fdtype, [offs[-1], w], fraw[: offs[-1] * w * 4])
        out_t[p + "/offsets"] = ("I64", [len(offs)], struct.pack("<%dq" % len(offs), *offs))
        out_names.append([p, rec["name"]])
    rmeta["algorithms"] = out_names
    meta["legible_replays"] = json.dumps(rmeta, separators=(",", ":"))
    write_safetensors(os.path.join(a.dst, "replays.safetensors"), meta, out_t)
    json.dump(out_r, open(os.path.join(a.dst, "rollouts.json"), "w"), separators=(",", ":"))
    calib = summary.get("diagnostics", {}).get("posterior_legibility", {}).get("calibration")
    diagnostics = {"posterior_legibility": {"calibration": calib}} if calib else {}
    json.dump({"seed": summary["seed"], "config": summary["config"], "algorithms": out_alg,
               "diagnostics": diagnostics},
              open(os.path.join(a.dst, "summary.json"), "w"), indent=1)


if __name__ == "__main__":
    main()
