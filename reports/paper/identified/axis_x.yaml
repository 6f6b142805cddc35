# identified by feeddrive_ros identifier from reports/paper/bags/identification_sine, reports/paper/bags/constant_velocity_sweep
# fit: quality of this identification (velocities m/s, RMS N); not a node parameter
/**:
  ros__parameters:
    x:
      mass: 57.65
      friction:
        model: gaussian
        conventional: {coulomb: 1.0828712117647104, static: 1.0828712117647104, viscous: 136.80712236543752,
          stribeck_velocity: 0.0, stribeck_exponent: 2.0}
        gaussian:
          positive:
            coulomb: 9.673756734786e-09
            viscous: 227.9178886469086
            height: [1.153009920371464, 0.30354349488082527, 0.794861065408864]
            center: [0.0003964442657366913, 0.005576990227539899, 0.009485740353602792]
            width: [0.004946882618923824, 0.0013771775684457421, 0.0008120845628063829]
          negative:
            coulomb: 0.0
            viscous: 248.59081793649906
            height: [-0.9228952636192331, -0.3327983492240929, -0.3616491648540156]
            center: [-0.0008456076926898352, -0.005821627466514271, -0.009484558191813031]
            width: [0.003997279593631159, 0.0013634232058154132, 0.0006788562777102126]
      fit:
        selected_by: held-out RMS, 3-fold cross-validation by pass
        source: [reports/paper/bags/constant_velocity_sweep, reports/paper/bags/identification_sine]
        acceleration_source: reference_corrected
        cutoff_hz: 10.0
        samples: 45825
        samples_used: 35819
        dropped_nan: 0
        dropped_other: 0
        velocity_range_positive: [0.000200122, 0.009506439]
        velocity_range_negative: [-0.009505355, -0.000200413]
        n_positive: 3
        n_negative: 3
        n_selection: smallest n within 0.25 % of the peak friction of the best 3-fold
          cross-validated RMS
        cv_rms_positive: [0.15975609, 0.065374542, 0.02942213, 0.01509931, 0.007824114]
        cv_rms_negative: [0.088316958, 0.081755008, 0.037083602, 0.00997315, 0.006560571]
        rms_heldout_conventional: 0.14118943
        rms_heldout_gaussian: 0.012795564
        rms_fit_conventional: 0.140882656
        rms_fit_gaussian: 0.012331457
        conventional_data: 45 constant-velocity plateaus
        plateaus_stick_slip: 1
        stribeck: false
        lugre_windows: 17
        lugre_rms_position: 2.04623e-07
      lugre: {bristle_stiffness: 2288255.7620888897, bristle_damping: 16902.17037949825}
