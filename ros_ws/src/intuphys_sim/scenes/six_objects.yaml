description: >
  The paper's 6-object scene (the figure is not available). A 3 x 2 grid with
  0.20 m between centres (gaps 0.05-0.10 m), every mass of the paper's colour
  code present and both radii: neighbours along x and y collide within the
  frame of a push towards them.
objects:
  - {name: red_large,    mass: 1.0,  radius: 0.075, color: red,   position: [0.0, 0.0]}
  - {name: green_small,  mass: 0.75, radius: 0.05,  color: green, position: [0.2, 0.0]}
  - {name: blue_large,   mass: 0.5,  radius: 0.075, color: blue,  position: [0.4, 0.0]}
  - {name: white_small,  mass: 0.25, radius: 0.05,  color: white, position: [0.0, 0.2]}
  - {name: red_small,    mass: 1.0,  radius: 0.05,  color: red,   position: [0.2, 0.2]}
  - {name: green_large,  mass: 0.75, radius: 0.075, color: green, position: [0.4, 0.2]}
