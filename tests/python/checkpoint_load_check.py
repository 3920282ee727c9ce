#!/usr/bin/env python3
"""Checks that a toda checkpoint loads in Python with torch.load.

    checkpoint_load_check.py CHECKPOINT_TEST_BINARY

Runs the C++ test CheckpointExport.WritesTheFileThePythonCheckLoads, which
writes a torch::nn::Linear(3, 2) with known weights after two optimizer steps
with known gradients, then:
  - loads the file with torch.load(weights_only=True) (plain torch.load where
    this torch has no weights_only);
  - loads ckpt["model"] into a torch.nn.Linear(3, 2) with load_state_dict;
  - replays the same two steps with torch.optim.AdamW, the learning rate and
    beta1 of each step taken from OpenPCDet's one-cycle formula over the
    checkpoint's own schedule fields, and requires the weights, exp_avg,
    exp_avg_sq and step counts to agree.

Exit status: 0 when everything agrees, 1 on any mismatch, 77 (skip) when
torch cannot be imported.
"""

import math
import os
import subprocess
import sys
import tempfile


def annealing_cos(start, end, pct):
    return end + (start - end) / 2 * (math.cos(math.pi * pct) + 1)


def one_cycle(opt, step):
    """(lr, beta1) of OpenPCDet's OneCycle at `step`."""
    total = opt["total_steps"]
    peak = int(opt["pct_start"] * total)
    lr_max = opt["lr"]
    low = lr_max / opt["div_factor"]
    mom_high, mom_low = opt["moms"]
    if step < peak:
        pct = step / peak
        return annealing_cos(low, lr_max, pct), annealing_cos(mom_high, mom_low, pct)
    pct = (step - peak) / (total - peak)
    return (annealing_cos(lr_max, low / opt["final_div_factor"], pct),
            annealing_cos(mom_low, mom_high, pct))


def main() -> int:
    if len(sys.argv) != 2:
        print(__doc__)
        return 1
    try:
        import torch
    except ImportError:
        print("torch is not installed: skipping")
        return 77

    failures = []

    def check(ok, what):
        if not ok:
            failures.append(what)

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "export.ckpt")
        env = dict(os.environ, TODA_CHECKPOINT_EXPORT=path)
        run = subprocess.run([sys.argv[1], "--gtest_filter=CheckpointExport.*"], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if run.returncode != 0 or not os.path.exists(path):
            print(run.stdout)
            print("the C++ test did not write the checkpoint")
            return 1
        try:
            ckpt = torch.load(path, weights_only=True)
            how = "torch.load(weights_only=True)"
        except TypeError:
            ckpt = torch.load(path)
            how = "torch.load"

    check(ckpt["format"] == "toda.checkpoint", "format")
    check(ckpt["version"] == 1, "version")
    check(ckpt["config_name"] == "python-check", "config_name")
    check(ckpt["epoch"] == 7, "epoch")
    opt = ckpt["optimizer"]
    check(opt["schedule_step"] == 2, "schedule_step")
    check(opt["total_steps"] == 10, "total_steps")

    linear = torch.nn.Linear(3, 2)
    linear.load_state_dict(ckpt["model"])

    # Replay with PyTorch's own AdamW.
    reference = torch.nn.Linear(3, 2)
    with torch.no_grad():
        reference.weight.copy_(torch.tensor([[0.5, -1.25, 2.0], [0.125, 3.0, -0.75]]))
        reference.bias.copy_(torch.tensor([0.25, -0.5]))
    grads = [
        (torch.tensor([[0.1, -0.2, 0.3], [-0.4, 0.5, -0.6]]), torch.tensor([1.0, -1.0])),
        (torch.tensor([[-0.3, 0.2, 0.1], [0.6, -0.5, 0.4]]), torch.tensor([0.5, 0.25])),
    ]
    adamw = torch.optim.AdamW(reference.parameters(), lr=1.0, betas=(0.9, 0.99), eps=1e-8,
                              weight_decay=opt["weight_decay"], foreach=False)
    for step, (gw, gb) in enumerate(grads):
        lr, beta1 = one_cycle(opt, step)
        for group in adamw.param_groups:
            group["lr"] = lr
            group["betas"] = (beta1, 0.99)
        reference.weight.grad = gw
        reference.bias.grad = gb
        adamw.step()

    for name, param in (("weight", reference.weight), ("bias", reference.bias)):
        check(torch.allclose(linear.state_dict()[name], param.detach(), rtol=1e-6, atol=1e-7),
              f"model.{name}: {linear.state_dict()[name].tolist()} vs AdamW {param.detach().tolist()}")
        state = opt["state"][name]
        ref = adamw.state[param]
        check(torch.allclose(state["exp_avg"], ref["exp_avg"], rtol=1e-6, atol=1e-9), f"{name} exp_avg")
        check(torch.allclose(state["exp_avg_sq"], ref["exp_avg_sq"], rtol=1e-6, atol=1e-12),
              f"{name} exp_avg_sq")
        check(state["step"] == int(ref["step"]), f"{name} step {state['step']} vs {int(ref['step'])}")

    if failures:
        print(f"loaded with {how}; mismatches:")
        for f in failures:
            print("  " + f)
        return 1
    print(f"checkpoint loaded with {how}; weights and optimizer state match torch.optim.AdamW")
    return 0


if __name__ == "__main__":
    sys.exit(main())
