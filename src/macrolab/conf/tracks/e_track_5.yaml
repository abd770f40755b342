# E-Track 5, TORCS's oval track (tracks/oval/e-track-5, by Eric Espie), exactly as TORCS defines
# it: 20 m wide, driven anticlockwise, every turn split into two equal halves as in TORCS's XML.
# Centreline length 1,621.73 m (400 m of straights + 700 deg of R100 arcs); it closes exactly.
# Banking, elevation and surfaces are not modelled (flat asphalt).
name: E-Track 5
source: TORCS 1.3 data/tracks/oval/e-track-5/e-track-5.xml
width_m: 20
orientation: anticlockwise
closed: true
segments:
  - {name: s1, type: str, length_m: 100}
  - {name: t1-1, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: t1-2, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: t2-1, type: rgt, radius_m: 100, arc_deg: 42.5}
  - {name: t2-2, type: rgt, radius_m: 100, arc_deg: 42.5}
  - {name: t3-1, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: t3-2, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: s2, type: str, length_m: 200}
  - {name: t4-1, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: t4-2, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: t5-1, type: rgt, radius_m: 100, arc_deg: 42.5}
  - {name: t5-2, type: rgt, radius_m: 100, arc_deg: 42.5}
  - {name: t6-1, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: t6-2, type: lft, radius_m: 100, arc_deg: 66.25}
  - {name: s3, type: str, length_m: 100}
# Named stretches an episode can be set to (simulator.section=<name>). `default` is the section
# every experiment drives unless told otherwise (simulator.section: default): from the start line
# (standing start) to 390 m, through s1 and the whole first left turn t1 and 58.7 m into the
# right turn t2, which the scripted demonstrator drives in about 15 s, like the paper's 15 s
# section. The paper does not say where its section lies: this one is our choice, for E-Track 5
# only; a track whose file names no `default` gets one computed in track terms (start line
# through the first corner and 60 m beyond, Track.default_section). The others are examples.
sections:
  default: {start_m: 0.0, end_m: 390.0}          # s1, t1, into t2: E-Track 5's experiment section
  first_half: {start_m: 0.0, end_m: 810.865}     # s1 .. end of t3 ... to the middle of s2
  second_half: {start_m: 810.865, end_m: 0.0}    # middle of s2 .. through t4-t6 .. s3 to the line
  t1_to_t3: {start_m: 50.0, end_m: 710.865}      # mid s1 to end of t3: the first left-right-left
