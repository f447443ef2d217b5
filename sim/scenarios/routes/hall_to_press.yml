# A route on the factory's road map (maps/factory.geojson): from the hall junction along the
# main aisle (3.4 m, two lanes, through the hall door) to the first press's junction, then a
# right turn in place into the press spur (1.6 m, one lane) to its holding point. The world is the
# route's centre line at its narrowest width (1.6 m), so the aisle is narrower here than on the
# map. Run it with the graph whose mission comes from the `route` operator:
#   forkflow sim --dataflow dataflows/route.yml sim/scenarios/routes/hall_to_press.yml
name: hall_to_press
map: { file: ../../../maps/factory.geojson, from: j_hall, to: h_press1 }
speed: 1.5
time_limit_s: 90
