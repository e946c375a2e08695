# The paper's Section 6 cameras: on-board u0=345, v0=245, lambda=868/878; fixed u0=302, v0=272,
# lambda=571 zoomed to 1596/1597; skew 1.53 rad. R_EC_hat is eq. (63) (R_x(4.15 deg)); the true
# R_EC is 4 deg away from it (about the y axis). Gains in SI units.
teacher: !Zooming
  A_f: {l1: 571.0, l2: 571.0, u0: 302.0, v0: 272.0, phi: 1.53}
  A_star: {l1: 1596.0, l2: 1597.0, u0: 302.0, v0: 272.0, phi: 1.53}
# Exactly the paper's controller: no precision stage.
controller: !Tbz
  gains: {lambda_w: 1.0, k_n0: 1.0, k_n1: 0.5, k_n2: 0.5}
  refine: !NoRefine {}
A: {l1: 868.0, l2: 878.0, u0: 345.0, v0: 245.0, phi: 1.53}
A_hat: {l1: 868.0, l2: 878.0, u0: 345.0, v0: 245.0, phi: 1.53}
X_EC: {xyz: [0.06, 0.0, 0.02], rpy_deg: [0.0, 4.0, 0.0]}
X_EC_hat: {xyz: [0.06, 0.0, 0.02], rpy_deg: [4.15, 0.0, 0.0]}
duration: 20.0
