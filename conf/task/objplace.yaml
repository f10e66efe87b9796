# ObjPlace: push a given object to a target point at least 2 m away.
name: objplace
label: ObjPlace
rewards:             # decrease of the object's static geodesic to the target, plus:
  step: -0.002
  success: 10.0
  opened: 0.0
  closed: 0.0
