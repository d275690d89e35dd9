"""Instructions and flops per env-step of the two kernels, counted by `scripts/kernel_counts.py`
(callgrind, Compensation-v0 with randomization="paper"): what the throughput suite's
flop/s and fraction of peak are computed from. Written by `scripts/kernel_counts.py --write`."""

#: Where the counts were taken.
SOURCE = {"commit": "f7c3aa4", "num_envs": 256, "steps": [20, 60], "machine": "x86_64"}

#: Per env-step, by kernel.
COUNTS = {
    "scalar": {"instructions": 6190.6, "flops_f64": 1691.4, "flops_f32": 0.0, "fp_instructions": 1211.9},
    "simd": {"instructions": 2284.1, "flops_f64": 1561.8, "flops_f32": 0.0, "fp_instructions": 522.6},
}
