# ObjPlace: push a given object to a target point at least 2 m away.
name: objplace
label: ObjPlace
