"""Scores of a shadow mask against a reference mask."""
import numpy as np


def shadow_edge(shadow, domain):
    """Pixels of the domain that touch a pixel of the other class (4-neighbours), ``(h, w) bool``."""
    edge = np.zeros_like(shadow, dtype=bool)
    for axis in (0, 1):
        a = np.swapaxes(shadow, 0, axis)
        d = np.swapaxes(domain, 0, axis)
        e = np.swapaxes(edge, 0, axis)
        differ = (a[1:] != a[:-1]) & d[1:] & d[:-1]
        e[1:] |= differ
        e[:-1] |= differ
    return edge


def _nearest_distance(points, targets):
    """For each of ``points`` ``(p, 2)`` the distance to the nearest of ``targets`` ``(t, 2)``."""
    out = np.empty(len(points))
    targets = targets.astype(np.float64)
    chunk = max(1, (1 << 22) // len(targets))
    for s in range(0, len(points), chunk):
        p = points[s:s + chunk].astype(np.float64)
        d2 = ((p[:, None, :] - targets[None, :, :]) ** 2).sum(axis=2)
        out[s:s + chunk] = np.sqrt(d2.min(axis=1))
    return out


def compare_masks(shadow, reference, domain):
    """IoU, wrong fraction and worst edge distance of ``shadow`` against ``reference``.

    Parameters
    ----------
    shadow, reference : (h, w) bool
        True where in shadow.
    domain : (h, w) bool
        Pixels that count (those the light reaches when shadows are off).

    Returns
    -------
    dict
        ``iou`` of the shadow sets in the domain (1.0 when both are empty);
        ``wrong_fraction`` of domain pixels; ``max_edge_distance_px``, the largest
        distance from a wrong pixel to the reference's shadow edge (0 when nothing is
        wrong, the image diagonal when the reference has no edge to measure from).
    """
    shadow = np.asarray(shadow, dtype=bool) & domain
    reference = np.asarray(reference, dtype=bool) & domain
    inter = np.count_nonzero(shadow & reference)
    union = np.count_nonzero(shadow | reference)
    wrong = (shadow != reference) & domain
    n_domain = max(np.count_nonzero(domain), 1)
    result = {
        "iou": float(inter / union) if union else 1.0,
        "wrong_fraction": float(np.count_nonzero(wrong) / n_domain),
        "max_edge_distance_px": 0.0,
    }
    if wrong.any():
        edge = np.argwhere(shadow_edge(reference, domain))
        if len(edge) == 0:
            result["max_edge_distance_px"] = float(np.hypot(*shadow.shape))
        else:
            result["max_edge_distance_px"] = float(_nearest_distance(np.argwhere(wrong), edge).max())
    return result
