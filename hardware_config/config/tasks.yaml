# Task library (DESIGN.md conventions): name, instruction, manipulated object o_B, destination d_B.
# Object names are those published on /causeway/objects.
tasks:
  - name: button
    instruction: press the button
    manipulated_object: button
    destination: null
    aliases: [push the button]
  - name: plate
    instruction: put the bowl on the plate
    manipulated_object: bowl
    destination: plate
    aliases: [place the bowl on the plate]
  - name: shelf
    instruction: put the bowl on the shelf
    manipulated_object: bowl
    destination: shelf
    aliases: [place the bowl on the shelf]
  - name: corn
    instruction: put the corn in the drawer
    manipulated_object: corn
    destination: drawer
    aliases: [place the corn in the drawer]
