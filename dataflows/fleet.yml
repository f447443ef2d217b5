# Three forklifts sharing the factory under the fleet manager, each forklift its own graph
# (dataflows/fleet_robot.yml) as its own processes, namespaced by its robot id; the manager
# offboard. All on this computer:
#
#   forkflow run dataflows/fleet.yml --speed 5
#
# or one machine each (the manager, then each truck):
#
#   forkflow run dataflows/fleet.yml --machine offboard
#   forkflow run dataflows/fleet.yml --machine forklift-2
#
#   offboard:   fleet manager (tcp/127.0.0.1:7460, a zenoh router)
#                 ▲ progress   │ orders            (each forklift's fleet_link)
#   ────────────────┼────────────┼─────────────────────────────────────────────
#   forklift-k: route ─▶ lidar ─▶ costmap ─▶ fsm ─▶ planner ─▶ clmpc ─▶ bridge
#
# Each forklift starts parked at the map's parking places in order (charger, park_1, park_2),
# its router on a free loopback port connected to the manager's, so `forkflow monitor --connect
# tcp/127.0.0.1:7460` sees all three. The simulated forklifts share one world through the
# manager's router: each one's lidar sees the others, and touching one is a collision. Each
# forklift's run ends at `time_limit_s` of simulated time, judged by what it touched; the fleet
# succeeds when every mission was done and nothing was touched.
#
# `forkflow check dataflows/fleet.yml` validates it (and the forklifts' graph).
fleet:
  map: ../maps/factory.geojson
  missions: 1            # per forklift: home → pick station → drop station → home
  seed: 7                # which stations
  listen: tcp/127.0.0.1:7460

forklifts:
  graph: fleet_robot.yml
  robots: [forklift-1, forklift-2, forklift-3]
  time_limit_s: 700
