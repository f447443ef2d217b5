# The default graph split over two machines joined by zenoh over mutual TLS: the forklift (`robot`:
# bridge, lidar, costmap, fsm, planner, clmpc) and an offboard computer (`offboard`: the mission
# source and a monitor). Run each side with its own supervisor:
#
#   forkflow run dataflows/split.yml --machine robot      # on the truck
#   forkflow run dataflows/split.yml --machine offboard   # on the offboard computer
#
#   offboard:  mission ──mission──┐           monitor ◀── pose, state, cmd
#              ▲ pose             │ zenoh          ▲
#   ───────────┼──────────────────┼────────────────┼─────────────────────────────────────────
#   robot:     bridge ──scan──▶ lidar ──▶ costmap ──▶ fsm ──▶ planner ──▶ clmpc ──cmd──▶ bridge
#
# Links inside a machine go over iceoryx2 shared memory; the four that cross (mission, and pose,
# state, cmd to the offboard side) go over zenoh, each put only while the other side subscribes.
# Each machine's supervisor is a zenoh router on the machine's `listen` endpoints; the offboard
# one connects to the robot's. As shipped both sides listen on loopback, so the two commands above
# also work in two terminals of one computer. Between two computers, put each machine's own
# address in its `listen` and the robot's in the offboard's `connect` (multicast scouting stays
# off: zenoh only talks to the endpoints written here).
#
# Every link is mutual TLS: each side presents a certificate, `forklift-1.robot` and
# `forklift-1.offboard`, and takes only certificates of the same CA. As shipped they come from
# the development CA, made on the first run (good for one computer's rehearsals); between two
# computers make a site CA once and name it on each machine (docs/security.md):
#
#   forkflow certs init site-ca
#   forkflow certs issue site-ca forklift-1.robot --role robot --ip <the truck's address>
#   forkflow certs issue site-ca forklift-1.offboard --role offboard --ip <the offboard's address>
#   # then, per machine:  zenoh: { listen: [...], certs: ../site-ca }   (ca.key stays behind)
#
# If the offboard side goes away mid-run, the robot carries on with the mission it already has
# and reports the lost machine; the run's result is shared with both sides.
robot: forklift-1

machines:
  - name: robot
    zenoh: { listen: [tls/127.0.0.1:7457] }
  - name: offboard
    zenoh: { listen: [tls/127.0.0.1:7458], connect: [tls/127.0.0.1:7457] }

nodes:
  # The world: the simulated forklift (the CAN bridge takes its place on a real truck).
  - id: bridge
    machine: robot
    operator: sim_bridge
    params: { scenario: ../sim/scenarios/right_obstacle.yml }
    inputs:
      cmd: { from: safety/cmd, delay: 1 }   # what the safety layer passes on, a tick later
      safety: { from: safety/status, delay: 1 }   # its interventions, for the report
      state: { from: fsm/state, delay: 1 }
      path: { from: planner/path, delay: 1 }

  # Offboard: the corridor and goal to drive to.
  - id: mission
    machine: offboard
    operator: mission_source
    params: { scenario: ../sim/scenarios/right_obstacle.yml }
    inputs:
      pose: bridge/pose

  # Offboard: what the forklift is doing, one line a second (read-only).
  - id: monitor
    machine: offboard
    operator: monitor
    inputs:
      pose: bridge/pose
      state: fsm/state
      cmd: clmpc/cmd

  - id: lidar
    machine: robot
    operator: lidar
    inputs:
      scan: bridge/scan
      pose: bridge/pose
      mission: mission/mission

  - id: costmap
    machine: robot
    operator: costmap
    inputs:
      points: lidar/points
      pose: bridge/pose
      mission: mission/mission

  - id: fsm
    machine: robot
    operator: fsm
    inputs:
      pose: bridge/pose
      mission: mission/mission
      grid: costmap/grid
      path: { from: planner/path, delay: 1 }
      cmd: { from: clmpc/cmd, delay: 1 }

  - id: planner
    machine: robot
    operator: planner
    params: { smoothing_window_m: 2.0 }
    inputs:
      grid: costmap/grid
      pose: bridge/pose
      mission: mission/mission
      state: fsm/state

  - id: clmpc
    machine: robot
    operator: clmpc
    inputs:
      pose: bridge/pose
      mission: mission/mission
      state: fsm/state
      path: planner/path
      grid: costmap/grid

  # The safety layer, which trusts none of the stages above: the raw scan and the odometry against
  # the tracker's command (protective and warning fields, the truck's limits, a latched stop).
  # The bridge drives what it passes on.
  - id: safety
    machine: robot
    operator: safety
    inputs:
      odom: bridge/odom
      scan: bridge/scan
      forks: bridge/forks
      estop: bridge/estop   # the drive's emergency-stop circuit: a stop holds until reset
      tracker: clmpc/cmd
