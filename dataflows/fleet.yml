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
#   offboard:   fleet manager (tls/127.0.0.1:7460, a zenoh router)
#                 ▲ progress   │ orders            (each forklift's fleet_link)
#   ────────────────┼────────────┼─────────────────────────────────────────────
#   forklift-k: route ─▶ lidar ─▶ costmap ─▶ fsm ─▶ planner ─▶ clmpc ─▶ bridge
#
# Each forklift starts parked at the map's parking places in order (charger, park_1, park_2),
# its router on a free loopback port connected to the manager's, so `forkflow monitor --connect
# tls/127.0.0.1:7460` sees all three. The simulated forklifts share one world through the
# manager's router: each one's lidar sees the others, and touching one is a collision. Each
# forklift's run ends at `time_limit_s` of simulated time, judged by what it touched; the fleet
# succeeds when every mission was done and nothing was touched.
#
# Every link is mutual TLS (docs/security.md): the manager presents `fleet-manager`, each
# forklift `<robot>.robot`, all from the development CA unless `certs:` names the site's; the
# manager's router lets each forklift's certificate put only that forklift's progress, footprint
# and taps, and nobody but the manager put orders.
#
# `forkflow check dataflows/fleet.yml` validates it (and the forklifts' graph).
fleet:
  map: ../maps/factory.geojson
  missions: 1            # per forklift: home → pick station → drop station → home
  seed: 7                # which stations
  listen: tls/127.0.0.1:7460   # mutual TLS; the development CA's certificates unless `certs:`

forklifts:
  graph: fleet_robot.yml
  robots: [forklift-1, forklift-2, forklift-3]
  time_limit_s: 700
