"""Appendix D of the thesis typed in as an independent oracle: T_7^0 (D.1)-(D.5) and J_omega (D.28)."""

import numpy as np

D = (0.070, 0.070, 0.075, 0.070, 0.070, 0.065)


def fk_closed_form(q, d=D):
    s1, s2, s3, s4, s5, s6 = np.sin(q[:6])
    c1, c2, c3, c4, c5, c6 = np.cos(q[:6])
    q7 = q[6]
    d1, d2, d3, d4, d5, d6 = d
    r11 = -c6 * (c5 * (c4 * (s1 * s3 - c1 * c2 * c3) - c1 * s2 * s4) - s5 * (c3 * s1 + c1 * c2 * s3)) + s6 * (
        s4 * (s1 * s3 - c1 * c2 * c3) + c1 * c4 * s2
    )
    r21 = c6 * (c5 * (c4 * (c1 * s3 + c2 * c3 * s1) + s1 * s2 * s4) - s5 * (c1 * c3 - c2 * s1 * s3)) - s6 * (
        s4 * (c1 * s3 + c2 * c3 * s1) - c4 * s1 * s2
    )
    r31 = -c6 * (c5 * (c2 * s4 - c3 * c4 * s2) - s2 * s3 * s5) - s6 * (c2 * c4 + c3 * s2 * s4)
    r12 = s5 * (c4 * (s1 * s3 - c1 * c2 * c3) - c1 * s2 * s4) + c5 * (c3 * s1 + c1 * c2 * s3)
    r22 = -s5 * (c4 * (c1 * s3 + c2 * c3 * s1) + s1 * s2 * s4) - c5 * (c1 * c3 - c2 * s1 * s3)
    r32 = s5 * (c2 * s4 - c3 * c4 * s2) + c5 * s2 * s3
    r13 = s6 * (c5 * (c4 * (s1 * s3 - c1 * c2 * c3) - c1 * s2 * s4) - s5 * (c3 * s1 + c1 * c2 * s3)) + c6 * (
        s4 * (s1 * s3 - c1 * c2 * c3) + c1 * c4 * s2
    )
    r23 = -s6 * (c5 * (c4 * (c1 * s3 + c2 * c3 * s1) + s1 * s2 * s4) - s5 * (c1 * c3 - c2 * s1 * s3)) - c6 * (
        s4 * (c1 * s3 + c2 * c3 * s1) - c4 * s1 * s2
    )
    r33 = s6 * (c5 * (c2 * s4 - c3 * c4 * s2) - s2 * s3 * s5) - c6 * (c2 * c4 + c3 * s2 * s4)
    x = (
        q7
        * (
            s6 * (c5 * (c4 * (s1 * s3 - c1 * c2 * c3) - c1 * s2 * s4) - s5 * (c3 * s1 + c1 * c2 * s3))
            + c6 * (s4 * (s1 * s3 - c1 * c2 * c3) + c1 * c4 * s2)
        )
        - d6 * (s5 * (c4 * (s1 * s3 - c1 * c2 * c3) - c1 * s2 * s4) + c5 * (c3 * s1 + c1 * c2 * s3))
        + d5 * (s4 * (s1 * s3 - c1 * c2 * c3) + c1 * c4 * s2)
        - d4 * (c3 * s1 + c1 * c2 * s3)
        - c1 * d3 * s2
        + d2 * s1
    )
    y = (
        -q7
        * (
            s6 * (c5 * (c4 * (c1 * s3 + c2 * c3 * s1) + s1 * s2 * s4) - s5 * (c1 * c3 - c2 * s1 * s3))
            + c6 * (s4 * (c1 * s3 + c2 * c3 * s1) - c4 * s1 * s2)
        )
        + d6 * (s5 * (c4 * (c1 * s3 + c2 * c3 * s1) + s1 * s2 * s4) + c5 * (c1 * c3 - c2 * s1 * s3))
        - d3 * s1 * s2
        - d5 * (s4 * (c1 * s3 + c2 * c3 * s1) - c4 * s1 * s2)
        - c1 * d2
        + d4 * (c1 * c3 - c2 * s1 * s3)
    )
    z = (
        q7 * (s6 * (c5 * (c2 * s4 - c3 * c4 * s2) - s2 * s3 * s5) - c6 * (c2 * c4 + c3 * s2 * s4))
        - d6 * (s5 * (c2 * s4 - c3 * c4 * s2) + c5 * s2 * s3)
        - d5 * (c2 * c4 + c3 * s2 * s4)
        + d1
        + c2 * d3
        - d4 * s2 * s3
    )
    return np.array([[r11, r12, r13, x], [r21, r22, r23, y], [r31, r32, r33, z], [0, 0, 0, 1.0]])


def jacobian_angular_closed_form(q):
    s1, s2, s3, s4, s5, _ = np.sin(q[:6])
    c1, c2, c3, c4, c5, _ = np.cos(q[:6])
    cols = [
        (0.0, 0.0, 1.0),
        (s1, -c1, 0.0),
        (-c1 * s2, -s1 * s2, c2),
        (-c3 * s1 - c1 * c2 * s3, c1 * c3 - c2 * s1 * s3, -s2 * s3),
        (s4 * (s1 * s3 - c1 * c2 * c3) + c1 * c4 * s2, c4 * s1 * s2 - s4 * (c1 * s3 + c2 * c3 * s1), -c2 * c4 - c3 * s2 * s4),
        (
            -s5 * (c4 * (s1 * s3 - c1 * c2 * c3) - c1 * s2 * s4) - c5 * (c3 * s1 + c1 * c2 * s3),
            s5 * (c4 * (c1 * s3 + c2 * c3 * s1) + s1 * s2 * s4) + c5 * (c1 * c3 - c2 * s1 * s3),
            -s5 * (c2 * s4 - c3 * c4 * s2) - c5 * s2 * s3,
        ),
        (0.0, 0.0, 0.0),
    ]
    return np.array(cols).T
