#!/usr/bin/env python3
"""Regenerate the rejected-checkpoint fixtures in data/bad/checkpoints from a real checkpoint.
Usage: scripts/make-bad-checkpoints.py GOOD.h5   (needs h5py; GOOD.h5 must hold touching contacts,
e.g. the final.h5 of data/scenes/bed-settle.toml)"""
import shutil, sys, h5py, os
good = sys.argv[1]
out = os.path.join(os.path.dirname(__file__), "..", "data", "bad", "checkpoints")
os.makedirs(out, exist_ok=True)
with open(os.path.join(out, "not-hdf5.h5"), "w") as f:
    f.write("this is a text file, not HDF5\n")
data = open(good, "rb").read()
open(os.path.join(out, "truncated.h5"), "wb").write(data[: len(data) // 2])
with h5py.File(os.path.join(out, "foreign.h5"), "w") as f:
    f.create_dataset("temperature", data=[1.0, 2.0, 3.0])
    f.attrs["producer"] = "another code"
p = os.path.join(out, "newer-version.h5")
shutil.copy(good, p)
with h5py.File(p, "r+") as f:
    del f.attrs["version"]
    f.attrs.create("version", 2, dtype="u4")
p = os.path.join(out, "missing-dataset.h5")
shutil.copy(good, p)
with h5py.File(p, "r+") as f:
    del f["particles/velocity"]
p = os.path.join(out, "wrong-length.h5")
shutil.copy(good, p)
with h5py.File(p, "r+") as f:
    del f["particles/mass"]
    f["particles"].create_dataset("mass", data=[1.0, 2.0])
p = os.path.join(out, "negative-offset.h5")
shutil.copy(good, p)
with h5py.File(p, "r+") as f:
    off = f["contacts/offset"][...]
    assert len(off) > 0, "the good checkpoint needs touching contacts"
    off[0] = -1.0e-4
    f["contacts/offset"][...] = off
