# identified by feeddrive_ros identifier from reports/paper/bags/identification_sine, reports/paper/bags/constant_velocity_sweep
# fit: quality of this identification (velocities m/s, RMS N); not a node parameter
/**:
  ros__parameters:
    y:
      mass: 58.93
      friction:
        model: gaussian
        conventional: {coulomb: 0.981585172591814, static: 0.981585172591814, viscous: 161.54682760346947,
          stribeck_velocity: 0.0, stribeck_exponent: 2.0}
        gaussian:
          positive:
            coulomb: 0.5721171059813023
            viscous: 230.18435678332435
            height: [0.5140293979996021, 0.27458974547601495, 0.1979639954091478,
              0.24273160698546584]
            center: [0.0018054228949867367, 0.005122798110040761, 0.006385207618173481,
              0.009484459027830303]
            width: [0.0025791594396307417, 0.0013373286020783237, 0.0011370572736680708,
              0.0007386592133879208]
          negative:
            coulomb: -0.6654444229149769
            viscous: 137.9702845523428
            height: [-0.35062281792803585, -0.2356394464126427, -0.3568467683247502]
            center: [-0.0019964775997835587, -0.005792008367634782, -0.009310636137069688]
            width: [0.0029104942388012314, 0.0012253197055824186, 0.00047250554283436916]
      fit:
        selected_by: held-out RMS, 3-fold cross-validation by pass
        source: [reports/paper/bags/constant_velocity_sweep, reports/paper/bags/identification_sine]
        acceleration_source: reference_corrected
        cutoff_hz: 10.0
        samples: 45825
        samples_used: 35847
        dropped_nan: 0
        dropped_other: 0
        velocity_range_positive: [0.000200827, 0.009505319]
        velocity_range_negative: [-0.00950483, -0.000200112]
        n_positive: 4
        n_negative: 3
        n_selection: smallest n within 0.25 % of the peak friction of the best 3-fold
          cross-validated RMS
        cv_rms_positive: [0.08530345, 0.064432628, 0.026834178, 0.022689339, 0.012797438]
        cv_rms_negative: [0.08144901, 0.059759203, 0.033946134, 0.003930041, 0.004017467]
        rms_heldout_conventional: 0.265310922
        rms_heldout_gaussian: 0.009466246
        rms_fit_conventional: 0.264915226
        rms_fit_gaussian: 0.003365558
        conventional_data: 45 constant-velocity plateaus
        plateaus_stick_slip: 1
        stribeck: false
        lugre_windows: 17
        lugre_rms_position: 1.25661e-07
      lugre: {bristle_stiffness: 1629044.995156151, bristle_damping: 11935.304304886604}
