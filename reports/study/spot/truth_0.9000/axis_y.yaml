# truth for the spot check: shipped x 0.9
/**:
  ros__parameters:
    y:
      mass: 58.93
      friction:
        model: gaussian
        conventional: {coulomb: 0.959445, static: 0.959445, viscous: 124.97400000000002,
          stribeck_velocity: 0.0, stribeck_exponent: 2.0}
        gaussian:
          positive:
            coulomb: 0.57645
            viscous: 126.81
            height: [0.4662, 0.7668, 0.95319]
            center: [0.00176, 0.00587, 0.0102]
            width: [0.00198, 0.00273, 0.00174]
          negative:
            coulomb: -0.57645
            viscous: 126.81
            height: [-0.334206, -0.21249, -0.319473]
            center: [-0.00196, -0.0058, -0.00931]
            width: [0.00299, 0.00122, 0.00047]
      drive: {node_id: 2, counts_per_metre: 40000000.0, rated_torque: 1.27, newtons_per_permille: 0.79796,
        following_error_limit: 0.001}
