description: >
  The paper's 8-object scene (the figure is not available). A 3 x 3 grid with
  0.20 m between centres and its centre left empty, two spheres of each mass
  of the paper's colour code, one of each radius: neighbours along the rows and
  columns collide within the frame of a push towards them, and a push into the
  empty centre reaches the far side in a second frame (non-stationary runs).
objects:
  - {name: red_large,    mass: 1.0,  radius: 0.075, color: red,   position: [0.0, 0.0]}
  - {name: green_small,  mass: 0.75, radius: 0.05,  color: green, position: [0.2, 0.0]}
  - {name: blue_large,   mass: 0.5,  radius: 0.075, color: blue,  position: [0.4, 0.0]}
  - {name: white_small,  mass: 0.25, radius: 0.05,  color: white, position: [0.0, 0.2]}
  - {name: white_large,  mass: 0.25, radius: 0.075, color: white, position: [0.4, 0.2]}
  - {name: blue_small,   mass: 0.5,  radius: 0.05,  color: blue,  position: [0.0, 0.4]}
  - {name: green_large,  mass: 0.75, radius: 0.075, color: green, position: [0.2, 0.4]}
  - {name: red_small,    mass: 1.0,  radius: 0.05,  color: red,   position: [0.4, 0.4]}
