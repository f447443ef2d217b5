# A mission with a bin on the factory's road map (maps/factory.geojson): from the store's
# junction up through the store door to the paper store, dock at store_a (forward, slowly, onto
# the station's pose), lift the forks and take the bin, back out to the store's cross aisle,
# carry it (the bigger loaded footprint) down the aisle, through the hall door, into the first
# press's spur, dock at press_1, lower the forks and set the bin down, back out to the spur's
# holding point. Success: at the goal with the bin delivered and nothing touched.
#   forkflow sim --dataflow dataflows/route.yml sim/scenarios/routes/pick_and_drop.yml
name: pick_and_drop
map: { file: ../../../maps/factory.geojson, from: j_store, to: h_press1, pick: store_a, drop: press_1 }
speed: 1.5
time_limit_s: 240
