"""
The one integrator: classic fourth-order Runge-Kutta on ``f(t, x, u, params) -> dx/dt``.

The state is a tuple of components, each a Python float or an array: the paper arm's
four floats x = (q1, q2, dq1, dq2) (one arm: the plant and the offline simulation), the
same four as lane arrays (a batch), or (q, dq) as two arrays of n joints (an arm from its
URDF). The scheme is written once, below, per component, and its text is specialised to
the number of components when first used: a loop over a list of four costs more than
the dynamics on floats (BENCHMARKS.md), so the four-component form is the unrolled code
that the paper arm has always run.
"""

from typing import Callable

Dynamics = Callable[[float, tuple, tuple, object], tuple]

# One RK4 step of component {i}, as the lines of the loop body read it.
_SCHEME = """
def rk4_{size}(f, t, x, u, dt, substeps, params):
    h = dt / substeps
    hh = 0.5 * h
    h6 = h / 6.0
    {x}, = x
    for i in range(substeps):
        ti = t + i * h
        {a}, = f(ti, ({x},), u, params)
        {b}, = f(ti + hh, ({x_hh_a},), u, params)
        {c}, = f(ti + hh, ({x_hh_b},), u, params)
        {d}, = f(ti + h, ({x_h_c},), u, params)
        {update}
    return {x},
"""
_SPECIALISED = {}


def _specialised(size: int):
    scheme = _SPECIALISED.get(size)
    if scheme is None:
        names = range(1, size + 1)

        def each(pattern, sep=', '):
            return sep.join(pattern.format(i=i) for i in names)

        text = _SCHEME.format(
            size=size, x=each('x{i}'), a=each('a{i}'), b=each('b{i}'), c=each('c{i}'),
            d=each('d{i}'), x_hh_a=each('x{i} + hh * a{i}'),
            x_hh_b=each('x{i} + hh * b{i}'), x_h_c=each('x{i} + h * c{i}'),
            update=each('x{i} = x{i} + h6 * (a{i} + 2.0 * b{i} + 2.0 * c{i} + d{i})',
                        '\n        '))
        namespace = {}
        exec(compile(text, f'<rk4 of {size} components>', 'exec'), namespace)
        scheme = _SPECIALISED[size] = namespace[f'rk4_{size}']
    return scheme


def rk4(f: Dynamics, t: float, x, u, dt: float, substeps: int = 1, params=None) -> tuple:
    """
    Advance ``x`` from ``t`` to ``t + dt`` with ``substeps`` RK4 steps, ``u`` held.

    ``u`` is held constant over the interval (zero-order hold), as a sampled command is.
    ``x`` is a sequence of components (floats or arrays) and ``f`` returns as many;
    returns the new state as a tuple of them.
    """
    return _specialised(len(x))(f, t, x, u, dt, substeps, params)
