"""A hand-written numpy builder of the 12-DOF M, C, K of models/hps_typical.toml.

Written directly from thesis eqs 3.1–3.12 (not from the framework), as the
baseline the generated code is timed against in ``hpsnet bench``.  It takes
the same parameter vector (in the compiled system's parameter order, looked up
once by name) so both are timed on equal terms.
"""
import numpy as np

NAMES = ("J_SW", "J_C", "J_P", "m_H", "m_R", "J_FW", "J_CP", "m_T", "m_V", "K_C", "K_B", "K_P", "N",
         "K_TR", "l", "K_TT", "C_TT", "K_TL", "K_S", "K_V")


def make_builder(param_names):
    idx = [list(param_names).index(n) for n in NAMES]

    def build(p):
        (J_SW, J_C, J_P, m_H, m_R, J_FW, J_CP, m_T, m_V, K_C, K_B, K_P, N, K_TR, l, K_TT, C_TT, K_TL, K_S,
         K_V) = [p[i] for i in idx]
        M = np.diag([J_SW, J_C, J_P, m_H, m_R, J_FW, J_FW, J_CP, J_CP, m_T, m_T, m_V])
        K = np.zeros((12, 12))
        C = np.zeros((12, 12))
        K[0, 0] = K_C
        K[0, 1] = K[1, 0] = -K_C
        K[1, 1] = K_C + K_B
        K[1, 2] = K[2, 1] = -K_B
        K[2, 2] = K_B + K_P
        K[2, 4] = K[4, 2] = -K_P / N
        K[3, 3] = K_V
        K[3, 11] = K[11, 3] = -K_V
        K[4, 4] = K_P / N ** 2 + 2 * K_TR
        K[4, 5] = K[5, 4] = -l * K_TR
        K[4, 6] = K[6, 4] = -l * K_TR
        for w, c in ((5, 7), (6, 8)):
            K[w, w] = l * l * K_TR + K_TT
            K[w, c] = K[c, w] = -K_TT
            K[c, c] = K_TT
            C[w, w] = C[c, c] = C_TT
            C[w, c] = C[c, w] = -C_TT
        for h in (9, 10):
            K[h, h] = K_S + K_TL
            K[h, 11] = K[11, h] = -K_S
        K[11, 11] = K_V + 2 * K_S
        return M, C, K

    return build
