#!/usr/bin/python3
"""PyTorch-eager reference of posegen's `a2m` training step (Debian's python3-torch).

The same model and loss as posegen's a2m preset, written the way Action2Motion's
own code is: GRUCell loops frame by frame for the posterior, prior and decoder,
Lie-parameter decoder head, FK reconstruction loss over all frames, KL terms,
Adam. Teacher forcing is drawn once per batch (p = 0.6 feeds the model's own
prediction). Inputs are random poses of HumanAct12's shape (batch 128, 60 frames).

    /usr/bin/python3 bench/reference_a2m.py [--threads N] [--iters K]
Prints one line: "reference_a2m seconds_per_iteration=<s>".
"""
import argparse
import math
import time

import torch
from torch import nn

CHAINS = [[0, 1, 4, 7, 10], [0, 2, 5, 8, 11], [0, 3, 6, 9, 12, 15], [9, 13, 16, 18, 20, 22], [9, 14, 17, 19, 21, 23]]
REST = torch.tensor([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, -1, 0], [0, 1, 0], [0, -1, 0],
                     [0, -1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 0, 1],
                     [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0], [0, -1, 0],
                     [0, -1, 0]], dtype=torch.float32)


def exp_map(v):
    theta_sq = (v * v).sum(-1, keepdim=True)[..., None]
    small = theta_sq < 1e-8
    safe_sq = torch.where(small, torch.ones_like(theta_sq), theta_sq)
    theta = safe_sq.sqrt()
    a = torch.where(small, 1 - theta_sq / 6, theta.sin() / theta)
    b = torch.where(small, 0.5 - theta_sq / 24, (1 - theta.cos()) / safe_sq)
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(*v.shape[:-1], 3, 3)
    return torch.eye(3).expand_as(k) + a * k + b * k @ k


def forward_kinematics(pose, lengths):
    """pose (..., 24, 3), lengths (..., 24) -> joints (..., 24, 3)."""
    local = exp_map(pose)
    offsets = lengths[..., None] * REST
    positions = [None] * 24
    world = [None] * 24
    positions[0] = pose[..., 0, :]
    for chain in CHAINS:
        for i in range(1, len(chain)):
            j = chain[i]
            world[j] = local[..., j, :, :] if i == 1 else world[chain[i - 1]] @ local[..., j, :, :]
            positions[j] = positions[chain[i - 1]] + (world[j] @ offsets[..., j, :, None])[..., 0]
    return torch.stack(positions, -2)


class GRUStack(nn.Module):
    """Linear embedding then stacked GRUCells, stepped one frame at a time (Action2Motion's loop)."""

    def __init__(self, inputs, hidden, layers):
        super().__init__()
        self.embed = nn.Linear(inputs, hidden)
        self.gru = nn.ModuleList([nn.GRUCell(hidden, hidden) for _ in range(layers)])

    def init_hidden(self, batch):
        self.hidden = [torch.zeros(batch, cell.hidden_size) for cell in self.gru]

    def forward(self, x):
        h = self.embed(x)
        for i, cell in enumerate(self.gru):
            self.hidden[i] = cell(h, self.hidden[i])
            h = self.hidden[i]
        return h


class GaussianGRU(GRUStack):
    def __init__(self, inputs, hidden, latent, layers):
        super().__init__(inputs, hidden, layers)
        self.mu = nn.Linear(hidden, latent)
        self.logvar = nn.Linear(hidden, latent)

    def forward(self, x):
        h = super().forward(x)
        mu, logvar = self.mu(h), self.logvar(h)
        return mu + (0.5 * logvar).exp() * torch.randn_like(mu), mu, logvar


class DecoderGRULie(GRUStack):
    def __init__(self, inputs, hidden, layers, pose=72):
        super().__init__(inputs, hidden, layers)
        self.output = nn.Linear(hidden, pose)
        self.output_lie = nn.Linear(pose - 3, pose - 3)

    def forward(self, x):
        out = self.output(super().forward(x))
        lie = torch.tanh(self.output_lie(torch.tanh(out[:, 3:]))) * math.pi
        return torch.cat([out[:, :3], lie], -1)


def kl(mu1, logvar1, mu2, logvar2):
    k = 0.5 * (logvar2 - logvar1) + (logvar1.exp() + (mu1 - mu2) ** 2) / (2 * logvar2.exp()) - 0.5
    return k.sum() / mu1.shape[0]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--iters", type=int, default=6)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    batch, frames, classes, pose, hidden, latent = 128, 60, 12, 72, 128, 30
    condition = classes + 1
    posterior = GaussianGRU(pose + condition, hidden, latent, 1)
    prior = GaussianGRU(pose + condition, hidden, latent, 1)
    decoder = DecoderGRULie(pose + condition + latent, hidden, 2)
    params = list(posterior.parameters()) + list(prior.parameters()) + list(decoder.parameters())
    optimizer = torch.optim.Adam(params, lr=2e-4, betas=(0.9, 0.999), weight_decay=1e-5)

    poses = torch.randn(batch, frames, 24, 3) * 0.3
    lengths = torch.rand(batch, frames, 24) * 0.3 + 0.05
    joints = forward_kinematics(poses, lengths).detach()
    flat = poses.reshape(batch, frames, pose)
    labels = torch.arange(batch) % classes
    one_hot = nn.functional.one_hot(labels, classes).float()
    times = torch.arange(frames).float() / (frames - 1)

    def step():
        feed_predictions = torch.rand(()) < 0.6
        for m in (posterior, prior, decoder):
            m.init_hidden(batch)
        previous = torch.zeros(batch, pose)
        outputs, kld = [], 0
        for t in range(frames):
            c = torch.cat([one_hot, times[t].expand(batch, 1)], -1)
            z, mu_q, logvar_q = posterior(torch.cat([flat[:, t], c], -1))
            _, mu_p, logvar_p = prior(torch.cat([previous, c], -1))
            out = decoder(torch.cat([previous, c, z], -1))
            kld = kld + kl(mu_q, logvar_q, mu_p, logvar_p)
            outputs.append(out)
            previous = out if feed_predictions else flat[:, t]
        predicted = torch.stack(outputs, 1).reshape(batch, frames, 24, 3)
        recon = ((forward_kinematics(predicted, lengths) - joints) ** 2).mean(dim=(0, 2, 3)).sum()
        loss = recon + 0.001 * kld
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    step()
    start = time.perf_counter()
    for _ in range(args.iters):
        step()
    print(f"reference_a2m seconds_per_iteration={(time.perf_counter() - start) / args.iters:.4f}")


if __name__ == "__main__":
    main()
