# yaml-language-server: $schema=workflow.schema.json
# IO-MODA of the quarter car with driver for the head acceleration
#
# Walker, Stein & Ulsoy (2000), Section 4.2. The paper deduces every component
# compliant but the suspension's bushing: ranks 1 1 1 1 1 (system rank 5).

system: quarter car with driver
algorithm: io-moda

criteria:
  froi: 100        # rad/s
  alpha: 0.1
  epsilon: 0.12

# Bottom to top; the variants of each component by rank, rigid (rank 0) first.
components:
  - name: Tire
    variants:
      - fmu: ../fmus/quarter_car/TireR0.fmu
      - fmu: ../fmus/quarter_car/TireR1.fmu
  - name: Suspension
    variants:
      - fmu: ../fmus/quarter_car/SuspensionR0.fmu
      - fmu: ../fmus/quarter_car/SuspensionR1.fmu
      - fmu: ../fmus/quarter_car/SuspensionR2.fmu
  - name: Seat
    variants:
      - fmu: ../fmus/quarter_car/SeatR0.fmu
      - fmu: ../fmus/quarter_car/SeatR1.fmu
  - name: LowerBody
    variants:
      - fmu: ../fmus/quarter_car/LowerBodyR0.fmu
      - fmu: ../fmus/quarter_car/LowerBodyR1.fmu
  - name: UpperBody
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
  head_acceleration: UpperBody.a

# The road's acceleration (a velocity input does not give it) and the force on
# the head (nothing sits on it) stay at zero.
hold: [Tire.a_base, UpperBody.F_top]
