# A forklift parked at the factory's charger (maps/factory.geojson), facing the dead end it drove
# into, with nothing to do of its own: a fleet manager gives it its missions
# (dataflows/fleet_robot.yml beside `forkflow fleet`). The run ends at the time limit. Not a
# scenario to run on its own: its route's first leg starts with a turn in a dead end too narrow
# for one.
name: parked_at_charger
map: { file: ../../../maps/factory.geojson, from: charger, to: j_hall }
start: [20.0, 7.0, -1.5707963267948966]
speed: 1.5
time_limit_s: 400
