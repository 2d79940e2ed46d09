"""The learned collision constraint as torch.autograd.Functions (imported on first use, so that
the exact side of lcollision works without PyTorch)."""

import numpy as np
import torch
from torch.autograd.function import once_differentiable


def _value_and_grad(ctx, z, detector, logit):
    if not isinstance(z, torch.Tensor):
        raise ValueError("z: expected a torch.Tensor, got " + type(z).__name__)
    if not z.is_floating_point():
        raise ValueError("z: dtype must be floating point, got " + str(z.dtype))
    if z.dim() not in (1, 2):
        raise ValueError("z: shape must be [L] or [B, L], got " + str(list(z.shape)))
    zn = np.ascontiguousarray(z.detach().cpu().numpy(), dtype=np.float32)
    if not ctx.needs_input_grad[0] and not logit:  # no backward: the forward pass only
        v = detector.probability(zn)
        return torch.as_tensor(np.asarray(v), dtype=z.dtype, device=z.device)
    if logit:
        v, g = detector.logit_and_gradient(zn)
    else:
        v, g = detector.probability_and_gradient(zn)
    ctx.save_for_backward(torch.from_numpy(np.asarray(g)).to(device=z.device, dtype=z.dtype))
    return torch.as_tensor(np.asarray(v), dtype=z.dtype, device=z.device)


def _backward(ctx, grad_out):
    (g,) = ctx.saved_tensors
    if g.dim() == 2:  # batch: grad_out [B]
        return grad_out.unsqueeze(-1) * g, None
    return grad_out * g, None


class CollisionProbability(torch.autograd.Function):
    """p = sigmoid(classifier(z)); backward: d p / d z from the C++ detector (per row)."""

    @staticmethod
    def forward(ctx, z, detector):
        return _value_and_grad(ctx, z, detector, logit=False)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out):
        return _backward(ctx, grad_out)


class CollisionLogit(torch.autograd.Function):
    """logit = classifier(z) (log-odds); backward: d logit / d z from the C++ detector."""

    @staticmethod
    def forward(ctx, z, detector):
        return _value_and_grad(ctx, z, detector, logit=True)

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_out):
        return _backward(ctx, grad_out)
