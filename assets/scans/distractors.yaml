# Rigid distractors from the real scans (../shared/real/scans, MIT / YCB CC BY 4.0), built by
# assets/scan_models.py into assets/distractors/<id>/. density: an effective density (kg/m^3)
# over the convex collision pieces (hollow objects lower than their material), chosen so the
# mass is the real object's order of magnitude; the built masses are in distractors/index.json.
distractors:
- {id: blue_cup, scan: blue_cup, density: 600, description: "blue plastic cup with a handle, 10.5 cm"}
- {id: black_marker, scan: black_marker, density: 550, description: "black marker pen with its cap, 14.5 cm"}
- {id: glue_1, scan: glue_1, density: 700, description: "glue bottle standing upright, 12 cm"}
- {id: soap, scan: soap, density: 1000, description: "bar of soap in its wrapper, 8.7 cm"}
- {id: remote_controller_1, scan: remote_controller_1, density: 800, description: "TV remote control, 15.7 cm"}
- {id: medium_clamp, scan: medium_clamp, density: 1000, description: "plastic spring clamp (YCB medium clamp), 11 cm"}
