# Parameters of the NFSMS controller node: the paper's section 4 gains.
# Every name, default, unit and range comes from the one schema
# (fftsm_controller/law/gains.py GAIN_SPECS; table in docs/parameters.md).
controller_node:
  ros__parameters:
    k_a: 0.8  # Surface gain k_a on Sc, eq. (7) (1/s).
    k_b: 0.6  # Surface gain k_b on Sz, eq. (7) (1/s).
    s_m: 0.5  # Amplitude s_m of the surface factor N(e1), eq. (7) (-).
    s_n: 0.5  # Scale s_n of the surface factor N(e1), eq. (7) (rad^-s_r).
    s_r: 1.0  # Exponent s_r of the surface factor N(e1), eq. (7) (-).
    delta: 0.001  # Half-width delta of the singularity-free switch region of Sc, Sz, eqs. (8)-(9) (rad).
    alpha1: 1.2857142857142858  # Surface exponent alpha1 (large errors), eqs. (8)-(9) (-).
    beta1: 0.8823529411764706  # Surface exponent beta1 (small errors), eqs. (8)-(9) (-).
    alpha2: 1.2857142857142858  # Reaching-law exponent alpha2 (large errors), eq. (22) (-).
    beta2: 0.8823529411764706  # Reaching-law exponent beta2 (small errors), eq. (22) (-).
    gamma1: 0.8  # Reaching-law gain gamma1 on sig^(1+2 sigma2)(s), eq. (22) (1/s).
    gamma2: 0.6  # Reaching-law gain gamma2 on sig^(2 lambda2 - 1)(s), eq. (22) (1/s).
    gamma3: 0.4  # Reaching-law gain gamma3 on s, eq. (22) (1/s).
    ss_m: 0.5  # Amplitude ss_m of the reaching-law factor N(s), eq. (22) (-).
    ss_n: 1.2  # Scale ss_n of the reaching-law factor N(s), eq. (22) ((rad/s)^-ss_r).
    ss_r: 2.0  # Exponent ss_r of the reaching-law factor N(s), eq. (22) (-).
    eta: [0.8, 0.3, 2.0]  # Adaptation rates eta = diag(eta1, eta2, eta3), eq. (24) (-).
    eps_n: 0.1  # Adaptive-term constant epsilon_N, eqs. (23)-(24) (rad/s^2).
    upsilon: [0.01, 0.01, 0.01]  # Leakage upsilon = diag(upsilon1, upsilon2, upsilon3) of the adaptive law, eq. (24) (-).
