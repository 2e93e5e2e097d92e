# Adaptive intents, fitted by `intentloop fit-adaptive` on /tmp/intentloop-campaign/val_grid_urban.h5 (fit.json): the tolerance
# with the best validation mean mAP, 0.538618.
format: intentloop-adaptive-1
conforming: dynamic   # run with dynamic points where the last second followed the road graph
conforming_hash: "0ae7b504c1dcdf4f"   # its model.pt's content hash at the fit
otherwise: mixed   # run in the mode it was trained in, everywhere else
otherwise_hash: "dc656d028af3de74"
max_deviation_m: 0.25
history_s: 1
