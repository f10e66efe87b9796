"""A GRU over whole rollouts, with its memory reset where episodes start, and a backward pass
that computes the weight gradients in one matrix product each.

``torch.nn.GRU`` on CPU differentiates step by step: its backward adds a (3H x H)
gradient of ``weight_hh`` once per time step, and a third or more of a PPO
update went there (a profile of one update: 432 small matrix products and 1,428
additions). Here the backward runs the recurrence for the gradient of the hidden
state only, keeps every step's gate gradients, and then forms the gradients of
``weight_ih``, ``weight_hh``, both biases and the input each in one product
over all T x B rows.

The forward pass is ``nn.GRU``'s, operation for operation (PyTorch's GRU
cell: ``h' = (h - n) * z + n``); outputs and gradients agree with nn.GRU's to
float rounding (tested).
"""

from __future__ import annotations

import torch
from torch import nn

from cli import UsageError


def gru_sequence(gru: nn.GRU, x: torch.Tensor, state: torch.Tensor, starts: torch.Tensor):
    """``gru``'s single layer over x (T,B,F) from state (1,B,H), the state zeroed before each step t
    where ``starts[t]`` (T,B) is 1. Returns the outputs (T,B,H) and the final state (1,B,H)."""
    if gru.num_layers != 1 or gru.bidirectional or gru.batch_first or not gru.bias:
        raise UsageError("gru_sequence takes a one-layer, unidirectional, time-major nn.GRU with biases")
    keep = (1.0 - starts).unsqueeze(-1)  # T,B,1
    weights = (gru.weight_ih_l0, gru.weight_hh_l0, gru.bias_ih_l0, gru.bias_hh_l0)
    out, last = _GRUSequence.apply(x, state[0], keep, *weights)
    return out, last[None]


class _GRUSequence(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, h, keep, w_ih, w_hh, b_ih, b_hh):
        steps, batch, _ = x.shape
        input_gates = torch.addmm(b_ih, x.reshape(steps * batch, -1), w_ih.t()).view(steps, batch, -1)
        outs, previous, resets, updates, news, hidden_news = [], [], [], [], [], []
        for t in range(steps):
            h = h * keep[t]
            i_r, i_z, i_n = input_gates[t].chunk(3, dim=1)
            h_r, h_z, h_n = torch.addmm(b_hh, h, w_hh.t()).chunk(3, dim=1)
            r = (h_r + i_r).sigmoid()
            z = (h_z + i_z).sigmoid()
            n = (i_n + h_n * r).tanh()
            previous.append(h)
            h = (h - n) * z + n
            outs.append(h)
            resets.append(r), updates.append(z), news.append(n), hidden_news.append(h_n)
        stack = torch.stack
        ctx.save_for_backward(x, keep, w_ih, w_hh, stack(previous), stack(resets), stack(updates), stack(news),
                              stack(hidden_news))  # fmt: skip
        return stack(outs), h

    @staticmethod
    def backward(ctx, grad_out, grad_last):
        x, keep, w_ih, w_hh, previous, r, z, n, h_n = ctx.saved_tensors
        steps, batch, _ = x.shape
        grad_input_gates = torch.empty(steps, batch, 3 * w_hh.shape[1], dtype=x.dtype, device=x.device)
        grad_hidden_gates = torch.empty_like(grad_input_gates)
        grad_h = grad_last  # autograd passes zeros for an output that was not used
        for t in reversed(range(steps)):
            grad_h = grad_h + grad_out[t]
            grad_n = grad_h * (1 - z[t])
            grad_z = grad_h * (previous[t] - n[t])
            grad_n_pre = grad_n * (1 - n[t] * n[t])
            grad_r_pre = grad_n_pre * h_n[t] * r[t] * (1 - r[t])
            grad_z_pre = grad_z * z[t] * (1 - z[t])
            grad_input_gates[t] = torch.cat([grad_r_pre, grad_z_pre, grad_n_pre], dim=1)
            grad_hidden_gates[t] = torch.cat([grad_r_pre, grad_z_pre, grad_n_pre * r[t]], dim=1)
            grad_h = (grad_h * z[t] + grad_hidden_gates[t] @ w_hh) * keep[t]
        gi = grad_input_gates.view(steps * batch, -1)
        gh = grad_hidden_gates.view(steps * batch, -1)
        grad_x = (gi @ w_ih).view_as(x) if ctx.needs_input_grad[0] else None
        grad_w_ih = gi.t() @ x.reshape(steps * batch, -1)
        grad_w_hh = gh.t() @ previous.view(steps * batch, -1)
        return grad_x, grad_h, None, grad_w_ih, grad_w_hh, gi.sum(0), gh.sum(0)
