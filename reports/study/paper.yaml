# the paper's gains (Sec. 4.2)
/**:
  ros__parameters:
    configuration: F
    k_v: [40.0, 60.0]
    k_p: [1600.0, 3600.0]
    observer: {k_ev: 40.0, k_ed: 20.0}
