description: >
  The paper's 3-object scene (Choi & Yoon, Fig. "Experiment setups"; the figure
  itself is not available). Three spheres on a triangle whose centres are 0.20 m
  apart, so the gaps are 0.05-0.075 m: a 400 N push (about 1.7 N s) moves the
  pushed sphere 0.1-0.2 m within one 1/30 s frame, so pushes towards a
  neighbour collide in the frame of the push, and pushes away do not.
objects:
  - {name: red_large,   mass: 1.0,  radius: 0.075, color: red,   position: [0.0, 0.0]}
  - {name: green_small, mass: 0.75, radius: 0.05,  color: green, position: [0.2, 0.0]}
  - {name: blue_large,  mass: 0.5,  radius: 0.075, color: blue,  position: [0.1, 0.1732]}
