"""Runge-Kutta tableaux of the compiled integrators: one definition of each.

Dormand-Prince 5(4) (``DP5_*``, the combination functions ``dp5_*``)
    J. R. Dormand and P. J. Prince, "A family of embedded Runge-Kutta formulae",
    J. Comput. Appl. Math. 6 (1980) 19-26; Hairer, Norsett & Wanner, *Solving Ordinary
    Differential Equations I*, 2nd ed., Springer 1993, Table II.5.2 (coefficients) and
    II.4 (error estimate, step-size control). Seven stages, first-same-as-last (FSAL):
    the seventh stage is the derivative at the fifth-order solution. ``DP5_E*`` are the
    differences ``b_i - b*_i`` of the fifth- and fourth-order weights.

Dormand-Prince 8(5,3) (``DOP853_*``)
    Hairer, Norsett & Wanner, *Solving ODEs I*, Section II.10, and the published Fortran
    code ``dop853.f`` (E. Hairer, G. Wanner, version of 2004-10-11,
    http://www.unige.ch/~hairer/software.html), whose coefficient list is transcribed
    here digit for digit (the same decimal strings, hence the same binary64 values,
    scipy's ``DOP853`` uses). Twelve stages plus FSAL; ``DOP853_E5`` and ``DOP853_E3`` are
    the fifth- and third-order error estimators combined as in ``dop853.f``
    (``err = h |e5|^2 / sqrt(|e5|^2 + 0.01 |e3|^2)``).

The combination functions are the single source of the stage sums and the error
combination for every DP5(4) kernel: the scalar EHA kernel, the lane kernel, the piezo
pump and the generic stepper (:mod:`plants._dp5`). Each is a fixed expression tree (strict
IEEE, no fast-math): a kernel that uses them performs the same operations in the same
order, so their results agree bit for bit. Scalars in, scalar out; they inline.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plants._components import _FAST

# ---- Dormand-Prince 5(4) ---------------------------------------------------------------
DP5_C2, DP5_C3, DP5_C4, DP5_C5 = 0.2, 0.3, 0.8, 8.0 / 9.0
DP5_A21 = 1.0 / 5.0
DP5_A31, DP5_A32 = 3.0 / 40.0, 9.0 / 40.0
DP5_A41, DP5_A42, DP5_A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
DP5_A51, DP5_A52, DP5_A53, DP5_A54 = (19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0,
                                      -212.0 / 729.0)
DP5_A61, DP5_A62, DP5_A63, DP5_A64, DP5_A65 = (9017.0 / 3168.0, -355.0 / 33.0,
                                               46732.0 / 5247.0, 49.0 / 176.0,
                                               -5103.0 / 18656.0)
# fifth-order weights (b2 = 0, b7 = 0: the FSAL stage only enters the error estimate)
DP5_B1, DP5_B3, DP5_B4, DP5_B5, DP5_B6 = (35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0,
                                          -2187.0 / 6784.0, 11.0 / 84.0)
# b - b* (fifth minus fourth order; e2 = 0)
DP5_E1 = 71.0 / 57600.0
DP5_E3 = -71.0 / 16695.0
DP5_E4 = 71.0 / 1920.0
DP5_E5 = -17253.0 / 339200.0
DP5_E6 = 22.0 / 525.0
DP5_E7 = -1.0 / 40.0
#: order of the error estimate's embedded (lower-order) solution + 1: the exponent 1/5 of
#: the elementary step-size controller
DP5_ERROR_EXPONENT = 0.2


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_stage2(y, h, k1):
    """State of stage 2: ``y + h a21 k1`` (evaluated as ``y + (h a21) k1``)."""
    return y + h * DP5_A21 * k1


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_stage3(y, h, k1, k2):
    """State of stage 3: ``y + h (a31 k1 + a32 k2)``."""
    return y + h * (DP5_A31 * k1 + DP5_A32 * k2)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_stage4(y, h, k1, k2, k3):
    """State of stage 4: ``y + h (a41 k1 + a42 k2 + a43 k3)``."""
    return y + h * (DP5_A41 * k1 + DP5_A42 * k2 + DP5_A43 * k3)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_stage5(y, h, k1, k2, k3, k4):
    """State of stage 5: ``y + h (a51 k1 + ... + a54 k4)``."""
    return y + h * (DP5_A51 * k1 + DP5_A52 * k2 + DP5_A53 * k3 + DP5_A54 * k4)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_stage6(y, h, k1, k2, k3, k4, k5):
    """State of stage 6: ``y + h (a61 k1 + ... + a65 k5)``."""
    return y + h * (DP5_A61 * k1 + DP5_A62 * k2 + DP5_A63 * k3 + DP5_A64 * k4
                    + DP5_A65 * k5)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_solution(y, h, k1, k3, k4, k5, k6):
    """Fifth-order solution at the step end (also the state of the FSAL stage 7):
    ``y + h (b1 k1 + b3 k3 + b4 k4 + b5 k5 + b6 k6)``."""
    return y + h * (DP5_B1 * k1 + DP5_B3 * k3 + DP5_B4 * k4 + DP5_B5 * k5 + DP5_B6 * k6)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def dp5_error(h, k1, k3, k4, k5, k6, k7):
    """Local error estimate (fifth minus fourth order):
    ``h (e1 k1 + e3 k3 + e4 k4 + e5 k5 + e6 k6 + e7 k7)``."""
    return h * (DP5_E1 * k1 + DP5_E3 * k3 + DP5_E4 * k4 + DP5_E5 * k5 + DP5_E6 * k6
                + DP5_E7 * k7)


# ---- Dormand-Prince 8(5,3), dop853.f ----------------------------------------------------
DOP853_STAGES = 12
_C8 = (0.0,
       0.526001519587677318785587544488e-01,
       0.789002279381515978178381316732e-01,
       0.118350341907227396726757197510,
       0.281649658092772603273242802490,
       0.333333333333333333333333333333,
       0.25,
       0.307692307692307692307692307692,
       0.651282051282051282051282051282,
       0.6,
       0.857142857142857142857142857142,
       1.0)
# the nonzero a_ij of dop853.f, row i (stage i + 1) from stage j + 1 (0-based)
_A8 = {
    (1, 0): 5.26001519587677318785587544488e-2,
    (2, 0): 1.97250569845378994544595329183e-2,
    (2, 1): 5.91751709536136983633785987549e-2,
    (3, 0): 2.95875854768068491816892993775e-2,
    (3, 2): 8.87627564304205475450678981324e-2,
    (4, 0): 2.41365134159266685502369798665e-1,
    (4, 2): -8.84549479328286085344864962717e-1,
    (4, 3): 9.24834003261792003115737966543e-1,
    (5, 0): 3.7037037037037037037037037037e-2,
    (5, 3): 1.70828608729473871279604482173e-1,
    (5, 4): 1.25467687566822425016691814123e-1,
    (6, 0): 3.7109375e-2,
    (6, 3): 1.70252211019544039314978060272e-1,
    (6, 4): 6.02165389804559606850219397283e-2,
    (6, 5): -1.7578125e-2,
    (7, 0): 3.70920001185047927108779319836e-2,
    (7, 3): 1.70383925712239993810214054705e-1,
    (7, 4): 1.07262030446373284651809199168e-1,
    (7, 5): -1.53194377486244017527936158236e-2,
    (7, 6): 8.27378916381402288758473766002e-3,
    (8, 0): 6.24110958716075717114429577812e-1,
    (8, 3): -3.36089262944694129406857109825,
    (8, 4): -8.68219346841726006818189891453e-1,
    (8, 5): 2.75920996994467083049415600797e1,
    (8, 6): 2.01540675504778934086186788979e1,
    (8, 7): -4.34898841810699588477366255144e1,
    (9, 0): 4.77662536438264365890433908527e-1,
    (9, 3): -2.48811461997166764192642586468,
    (9, 4): -5.90290826836842996371446475743e-1,
    (9, 5): 2.12300514481811942347288949897e1,
    (9, 6): 1.52792336328824235832596922938e1,
    (9, 7): -3.32882109689848629194453265587e1,
    (9, 8): -2.03312017085086261358222928593e-2,
    (10, 0): -9.3714243008598732571704021658e-1,
    (10, 3): 5.18637242884406370830023853209,
    (10, 4): 1.09143734899672957818500254654,
    (10, 5): -8.14978701074692612513997267357,
    (10, 6): -1.85200656599969598641566180701e1,
    (10, 7): 2.27394870993505042818970056734e1,
    (10, 8): 2.49360555267965238987089396762,
    (10, 9): -3.0467644718982195003823669022,
    (11, 0): 2.27331014751653820792359768449,
    (11, 3): -1.05344954667372501984066689879e1,
    (11, 4): -2.00087205822486249909675718444,
    (11, 5): -1.79589318631187989172765950534e1,
    (11, 6): 2.79488845294199600508499808837e1,
    (11, 7): -2.85899827713502369474065508674,
    (11, 8): -8.87285693353062954433549289258,
    (11, 9): 1.23605671757943030647266201528e1,
    (11, 10): 6.43392746015763530355970484046e-1,
}
# eighth-order weights (dop853.f's b1, b6 ... b12; the others are zero)
_B8 = {0: 5.42937341165687622380535766363e-2,
       5: 4.45031289275240888144113950566,
       6: 1.89151789931450038304281599044,
       7: -5.8012039600105847814672114227,
       8: 3.1116436695781989440891606237e-1,
       9: -1.52160949662516078556178806805e-1,
       10: 2.01365400804030348374776537501e-1,
       11: 4.47106157277725905176885569043e-2}
# dop853.f's bhh1, bhh2, bhh3: E3 = b - bhh at stages 1, 9, 12
_BHH8 = {0: 0.244094488188976377952755905512,
         8: 0.733846688281611857341361741547,
         11: 0.220588235294117647058823529412e-1}
# dop853.f's er1, er6 ... er12 (fifth-order estimator)
_ER8 = {0: 0.1312004499419488073250102996e-1,
        5: -0.1225156446376204440720569753e+1,
        6: -0.4957589496572501915214079952,
        7: 0.1664377182454986536961530415e+1,
        8: -0.3503288487499736816886487290,
        9: 0.3341791187130174790297318841,
        10: 0.8192320648511571246570742613e-1,
        11: -0.2235530786388629525884427845e-1}


def _dop853_arrays() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ns = DOP853_STAGES
    a = np.zeros((ns, ns))
    for (i, j), v in _A8.items():
        a[i, j] = v
    b = np.zeros(ns)
    for j, v in _B8.items():
        b[j] = v
    e3 = np.zeros(ns + 1)
    e3[:ns] = b
    for j, v in _BHH8.items():
        e3[j] -= v
    e5 = np.zeros(ns + 1)
    for j, v in _ER8.items():
        e5[j] = v
    return a, b, np.array(_C8), e3, e5


#: (12, 12) stage matrix, (12,) weights, (12,) nodes, (13,) third- and fifth-order error
#: estimators (the 13th entry multiplies the FSAL derivative; zero in both)
DOP853_A, DOP853_B, DOP853_C, DOP853_E3, DOP853_E5 = _dop853_arrays()
