# A route on the factory's road map (maps/factory.geojson) whose corridor turns out closed: from
# the hall junction along the main aisle to the second press's junction, but a pallet stack
# closes the aisle between the presses wall to wall (x = 42 m). The forklift stops short of it,
# waits, takes the corridor as closed, backs out to the first press's junction and is rerouted by
# the press spur, the one-way service lane and the second spur.
#   forkflow sim --dataflow dataflows/route.yml sim/scenarios/routes/closed_aisle.yml
name: closed_aisle
map: { file: ../../../maps/factory.geojson, from: j_hall, to: j_press2 }
speed: 1.5
obstacles:
  - box: [42.0, 15.0, 0.8, 3.8]
time_limit_s: 180
