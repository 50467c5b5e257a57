# yaml-language-server: $schema=workflow.schema.json
# IO-MODA of the quarter car with driver for the tire deflection, at rest
# under its weight, with a progressive main spring.
#
# The paper's car is linear; here the main spring's force is
# k_s (x + x^3/x0_s^2) and every mass carries its weight (g = 9.81). The
# spring is linearised where the car rests: its static deflection makes it
# stiffer than at x = 0, and a load carried by the driver (UpperBody.F_top,
# held) compresses it further. At epsilon 0.08 the load changes the ranks:
# unloaded, the seat and the lower body are kept (ranks 1 1 1 1 0); with a
# 2 kN load only the tire and the suspension (1 1 0 0 0), as in the paper's
# linear car at epsilon 0.12.

system: quarter car with driver, progressive spring
algorithm: io-moda

criteria:
  froi: 100        # rad/s
  alpha: 0.1
  epsilon: 0.08

# Bottom to top; the variants of each component by rank, rigid (rank 0) first.
components:
  - name: Tire
    parameters: {g: 9.81}
    variants:
      - fmu: ../fmus/quarter_car/TireR0.fmu
      - fmu: ../fmus/quarter_car/TireR1.fmu
  - name: Suspension
    parameters: {g: 9.81, p_s: 1, x0_s: 0.1}
    variants:
      - fmu: ../fmus/quarter_car/SuspensionR0.fmu
      - fmu: ../fmus/quarter_car/SuspensionR1.fmu
      - fmu: ../fmus/quarter_car/SuspensionR2.fmu
  - name: Seat
    parameters: {g: 9.81}
    variants:
      - fmu: ../fmus/quarter_car/SeatR0.fmu
      - fmu: ../fmus/quarter_car/SeatR1.fmu
  - name: LowerBody
    parameters: {g: 9.81}
    variants:
      - fmu: ../fmus/quarter_car/LowerBodyR0.fmu
      - fmu: ../fmus/quarter_car/LowerBodyR1.fmu
  - name: UpperBody
    parameters: {g: 9.81}
    variants:
      - fmu: ../fmus/quarter_car/UpperBodyR0.fmu
      - fmu: ../fmus/quarter_car/UpperBodyR1.fmu

# Velocities and accelerations go up the chain, compressive forces down it.
connections:
  - Tire.v -> Suspension.v_base
  - Tire.a -> Suspension.a_base
  - Suspension.F_base -> Tire.F_top
  - Suspension.v -> Seat.v_base
  - Suspension.a -> Seat.a_base
  - Seat.F_base -> Suspension.F_top
  - Seat.v -> LowerBody.v_base
  - Seat.a -> LowerBody.a_base
  - LowerBody.F_base -> Seat.F_top
  - LowerBody.v -> UpperBody.v_base
  - LowerBody.a -> UpperBody.a_base
  - UpperBody.F_base -> LowerBody.F_top

inputs:
  road_velocity: Tire.v_base

outputs:
  tire_deflection: Tire.deflection

# The road's acceleration (a velocity input does not give it) and the force on
# the head (nothing sits on it) stay at zero.
hold: [Tire.a_base, UpperBody.F_top]

# Where the car is linearised: at rest on a level road, the driver unloaded
# (trim: equilibrium is also the default, as a component is nonlinear).
operating_point:
  trim: equilibrium
  values:
    road_velocity: 0
    UpperBody.F_top: 0
