"""Writes the h5py fixtures read by tests/dataset_h5py.rs (run once by hand; not a test dependency).

    pip install h5py numpy   # h5py 3.16.0, HDF5 2.0.0
    python3 tests/dataset_fixtures/make_h5py_fixtures.py

Mimics robomimic 0.3's writers: scripts/dataset_states_to_obs.py (gzip obs, num_samples, env_args as
json.dumps(indent=4), total) and scripts/split_train_val.py (mask/<split> as np.array(keys, dtype="S")).
Demos are numbered from 1 like robomimic's human datasets, and there are 12 so that demo_10 sorts
after demo_9 only numerically.
"""
import json, os
import h5py
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
for libver, name in [("earliest", "h5py_robomimic_style.hdf5"), ("latest", "h5py_robomimic_style_latest.hdf5")]:
    with h5py.File(os.path.join(here, name), "w", libver=libver) as f:
        g = f.create_group("data")
        total = 0
        for i in range(1, 13):
            T = 3 + i % 4
            ep = g.create_group("demo_{}".format(i))
            ep.create_dataset("obs/robot0_eef_pos", data=np.arange(T * 3, dtype=np.float64).reshape(T, 3) * 0.01 + i, compression="gzip")
            ep.create_dataset("obs/robot0_gripper_qpos", data=np.full((T, 2), 0.04, dtype=np.float32))
            ep.create_dataset("actions", data=np.linspace(-1, 1, T * 4).reshape(T, 4))
            ep.create_dataset("rewards", data=np.eye(1, T, T - 1).ravel())
            ep.create_dataset("dones", data=np.eye(1, T, T - 1, dtype=np.int64).ravel())
            ep.attrs["num_samples"] = T
            total += T
        g.attrs["total"] = total
        g.attrs["env_args"] = json.dumps({"env_name": "Stack", "type": 1, "env_kwargs": {"control_freq": 20}}, indent=4)
        keys = ["demo_{}".format(i) for i in range(1, 13)]
        f.create_dataset("mask/train", data=np.array(keys[:10], dtype="S"))
        f.create_dataset("mask/valid", data=np.array(keys[10:], dtype="S"))
