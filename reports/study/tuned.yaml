# tuned by python -m feeddrive_ros.study, trial 272: max_error worst 0.7140 um
# controller --ros-args --params-file tuned.yaml
/**:
  ros__parameters:
    configuration: F
    k_v: [131.1739252263887, 70.7577161410888]
    k_p: [6269.908212276553, 11258.986060024487]
    observer: {k_ev: 70.41162973273343, k_ed: 11.582822024335506}
