# Part names per product family, for the symbolic drawing decoder (app/llm/symbolic/goal.py).
#
# A family is chosen by the first of its `words` found in the task sentence (or, when the task
# names no family, in the drawing's own text). The decoder sorts every part it finds into a role
# from its shape and place, and names it with the family's word for that role:
#   cover    a thin plate with nothing above it (the part that comes off first)
#   plate    a thin plate with something above it
#   box      a boxy part
#   metal    a boxy part in a metal tone (silver, gray, white, black); `box` when not given
#   slender  a tall, thin part
#   base     the part all the others rest on (only when the drawing shows one)
#   many     a boxy part drawn as two or more alike copies (a car's wheels); the family's
#            `box` word when not given
# `stack` lists the family's parts in the order they usually come off, the base left out, a
# word ending in "+" one that comes as copies: a drawing without words is named after it
# (drawing/stacks.py), so that different parts do not share one shape guess.
# `parts` lists further part words a parts list or a label in the drawing may use; any word of
# any family counts as a part name when the drawing's text says it.
default:
  roles: {cover: lid, plate: plate, box: block, slender: leg, base: base}
families:
  battery:
    words: [battery, batteries, cell, cells, pack, power bank, accumulator, ev]
    stack: [lid, board, plate, cell+]
    roles: {cover: lid, plate: plate, box: cell, slender: cell, base: case}
    parts: [cover, tray, spacer, module, busbar]
  laptop:
    words: [laptop, notebook, netbook]
    stack: [screen, keyboard, battery, board]
    roles: {cover: keyboard, plate: board, box: battery, metal: battery, base: case}
    parts: [screen, display, palmrest, fan, drive, ssd]
  phone:
    words: [phone, smartphone, handset, tablet]
    stack: [screen, battery, board]
    roles: {cover: lid, plate: board, box: battery, metal: battery, base: case}
    parts: [screen, display, cover, frame, camera]
  keypad:
    words: [keypad, numpad, keyboard, calculator, remote control]
    stack: [lid, key+, board]
    roles: {cover: lid, plate: board, box: key, metal: key, base: case}
    parts: [keycap, button, membrane]
  electronics:
    words: [electronic, device, circuit, pcb, remote, console, speaker,
            power supply, controller, raspberry, charger]
    stack: [lid, board, battery]
    roles: {cover: lid, plate: board, box: block, metal: battery, base: case}
    parts: [key, keycap, button, fan, heatsink, transformer, capacitor, shield, cover]
  seating:
    words: [stool, chair, bench, seat, sofa]
    stack: [seat, leg+]
    roles: {cover: seat, plate: shelf, box: block, slender: leg, base: base}
    parts: [rail, backrest, cushion, footrest, rung]
  table:
    words: [table, desk]
    stack: [top, drawer+, leg+]
    roles: {cover: top, plate: shelf, box: drawer, slender: leg, base: base}
    parts: [apron, rail]
  cabinet:
    words: [cabinet, drawer, dresser, shelf, shelving, bookcase, cupboard]
    stack: [top, drawer+]
    roles: {cover: top, plate: shelf, box: drawer, slender: post, base: frame}
    parts: [door, panel, plinth]
  tools:
    words: [toolbox, tool box, tool case, tool chest, toolkit, tool]
    stack: [handle, lid, tray]
    roles: {cover: lid, plate: tray, box: tray, slender: handle, base: case}
    parts: [insert, divider, bin, latch]
  toy:
    words: [toy, tower, blocks]
    roles: {cover: lid, plate: plate, box: block, slender: peg, base: base}
  gearbox:
    words: [gearbox, gear box, housing, transmission]
    stack: [cover, gear+, shaft+]
    roles: {cover: cover, plate: gear, box: gear, slender: shaft, base: housing, many: gear}
    parts: [gear, shaft, bearing, seal, cover]
  motor:
    words: [motor, electric motor, stepper]
    stack: [cap, brush+, shaft, rotor]
    roles: {cover: cap, plate: cap, box: rotor, metal: rotor, slender: shaft, base: can,
            many: brush}
    parts: [brush, bearing, stator, magnet, commutator, winding, can]
  fan:
    words: [fan, cooler, blower, ventilator]
    stack: [grille, fan, motor]
    roles: {cover: grille, plate: fan, box: motor, base: housing}
    parts: [blade, rotor, guard, hub, grille]
  vehicle:
    words: [car, truck, vehicle, buggy, kart, cart]
    stack: [body, motor, wheel+]
    roles: {cover: body, plate: chassis, box: motor, slender: axle, base: chassis, many: wheel}
    parts: [wheel, axle, motor, bumper, battery, body, chassis]
  router:
    words: [router, modem, access point, network switch]
    stack: [antenna+, cover, board]
    roles: {cover: cover, plate: board, box: block, slender: antenna, base: base,
            many: antenna}
    parts: [antenna, board, cover]
