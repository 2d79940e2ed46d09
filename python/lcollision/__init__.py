"""lcollision: exact self-collision detection of fixed-topology meshes on NumPy arrays, and the
learned collision constraint of LCollision (Tan, Pan, Manocha, AAAI 2021) as a differentiable
PyTorch function.

Exact side (no PyTorch needed)::

    import lcollision, numpy as np
    poses, faces, files = lcollision.load_family("../shared/data/scape")
    det = lcollision.SelfCollisionDetector(faces, poses[0])   # once per topology
    r = det.check(poses[3])            # float64 [#V, 3] -> CollisionResult
    r.pairs, r.depths, r.vertex_energy, r.energy, r.colliding
    rs = det.check(poses)              # [B, #V, 3] -> list of results (in parallel)

Learned side (model folders written by ``lcollision train-embedding`` / ``train-detector``)::

    space = lcollision.PoseSpace("model")            # decode / encode / latent_dim
    net = lcollision.Detector("model/detector.pt")
    z = torch.zeros(space.latent_dim, requires_grad=True)
    p = lcollision.collision_probability(z, net)     # torch scalar, differentiable in z
    r = lcollision.resolve(space, net, z.detach())   # certified collision response
    a = lcollision.keep_input_detail(space, net, V)   # resolve --input V --keep-detail
    a["mesh"]                                        # the mesh V itself, moved by the response
    s = lcollision.smooth_corrections(det, I, A, ok)  # resolve --sequence --smooth 1 (frames [T, #V, 3])

Arrays: vertices float64 C-contiguous [#V, 3] or [B, #V, 3]; faces integer [F, 3];
codes float32 (float64 is converted) [L] or [B, L]. Bad arguments raise ValueError naming
the argument; unreadable files raise OSError; other library errors RuntimeError.
"""

from ._lcollision import (  # noqa: F401
    Cascade,
    CollisionResult,
    Detector,
    PoseSpace,
    ResolveResult,
    SelfCollisionDetector,
    keep_input_detail,
    load_family,
    read_mesh,
    set_threads,
    smooth_corrections,
)
from . import _lcollision

__all__ = [
    "Cascade",
    "CollisionResult",
    "Detector",
    "PoseSpace",
    "ResolveResult",
    "SelfCollisionDetector",
    "collision_logit",
    "collision_probability",
    "keep_input_detail",
    "load_family",
    "read_mesh",
    "resolve",
    "set_threads",
    "smooth_corrections",
]


def resolve(space, detector, z, threshold=0.5, min_threshold=0.05, max_rounds=2,
            max_iterations=200, algorithm="slsqp", keep_in_box=True, exact_fallback=True,
            exact_refine=True, local_fallback=True, metric="latent", push_fallback=True,
            anchor=None):
    """Collision response: the nearest code to ``z`` (float [L]; a torch tensor is detached)
    that the classifier calls collision-free (probability <= threshold, tightened over up to
    ``max_rounds`` rounds towards ``min_threshold``), certified by the exact detector.

    Returns a ResolveResult: certified, solver_success, classifier_success, solver_status,
    iterations, ms, probability, threshold, distance, rounds, energy_before/_after,
    pairs_before/_after, fallback, fallback_domains, pushed, given_anchor, refine_t, exact_checks, z
    (float32 [L]), mesh_before/mesh_after (float64 [#V, 3]). ``exact_fallback``: when no round
    certifies, bisect the segment towards a collision-free anchor code with the exact detector
    (``fallback`` = True on the result); off, such a pose is returned with certified = False.
    ``local_fallback``: first move only the latent blocks of the domains that still collide to
    the anchor's, one domain at a time (``fallback_domains``). ``push_fallback``: also follow
    the exact collisions' separating displacement from the rounds' point (through the
    decoder's Jacobian) and keep that answer when it moves the mesh less (``pushed``).
    ``exact_refine``: pull a
    certified z back towards z* along [z*, z] to the exactly free point nearest z*
    (``refine_t``).
    ``metric``: "latent" (the rounds minimise ||z - z*||^2, the paper's) or "mesh" (the decoded
    mesh's squared displacement to first order plus the latent distance; 25-34% less mean
    drift for 1.5-2.1x the time on SCAPE, vlasic-samba and the built-in body).
    ``anchor`` (float [L], optional): the code the exact fallback heads for, when its decoded
    mesh is collision-free (one exact check; ``given_anchor`` on the result), instead of the
    reference pose's code (or the box centre); a colliding one is passed over. For the frames
    of an animation, the previous frame's answer (``resolve --sequence``).
    ``algorithm``: "slsqp" or "auglag". ``keep_in_box``: bound z to the latent box the
    detector was trained on (widened to contain z*; the CLI's default, ``--no-box`` lifts it).
    Releases the GIL while it runs.
    """
    return _lcollision._resolve(space, detector, _as_numpy_code(z, "z"), threshold,
                                min_threshold, max_rounds, max_iterations, algorithm, keep_in_box,
                                exact_fallback, exact_refine, local_fallback, metric,
                                push_fallback, None if anchor is None else _as_numpy_code(anchor, "anchor"))


def _as_numpy_code(z, arg):
    try:
        import torch
    except ImportError:  # pragma: no cover - the exact side works without torch
        torch = None
    if torch is not None and isinstance(z, torch.Tensor):
        z = z.detach().cpu().contiguous().numpy()
    return z


def collision_probability(z, detector):
    """P(colliding) of codes ``z`` (torch tensor [L] or [B, L]) under the learned detector, as
    a differentiable torch function: ``loss.backward()`` reaches ``z`` (gradients from the
    C++ detector's autograd, d p / d z). Returns a tensor of z's dtype, shape [] or [B].

    The float32 probability saturates at 1 deep inside the colliding region (its gradient is
    then 0); use :func:`collision_logit` there.
    """
    from ._torch import CollisionProbability
    return CollisionProbability.apply(z, detector)


def collision_logit(z, detector):
    """The classifier's logit (log-odds of colliding) of ``z``, differentiable like
    :func:`collision_probability` but without saturation."""
    from ._torch import CollisionLogit
    return CollisionLogit.apply(z, detector)
