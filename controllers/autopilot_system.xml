<?xml version="1.0"?>
<!--
  The inner loops of controllers/autopilot.py as a JSBSim <system>: what flies.

  The Python module is the specification (it is what harness/loops.py
  linearizes and what tests/test_autopilot_system.py checks this file against,
  step by step in flight). Each component below is one line of that module,
  with the same operations in the same order, so the two agree to the last
  bit except where libm and numpy round a sine, cosine or arctangent
  differently.

  Running inside the FDM, the inner loops cost no Python call per autopilot
  step: the harness writes (u, v) once per law step and reads the state back.
  Timing: the "clock" channel runs every frame and makes the "autopilot"
  channel run on the first frame after engagement and every
  harness/ap/frames-per-step frames after that. It runs after JSBSim's
  Propagate, so it sees the attitude, rates and altitude of the current frame
  (the airspeed, computed by Auxiliary later in the frame, is one frame old),
  and its commands act in the same frame's aerodynamics: a zero-order hold
  without delay.

  Units: SI and radians (JSBSim's feet are converted with 0.3048 m/ft); the
  turn-rate command is the paper's u (counter-clockwise positive).
-->
<system name="harness autopilot">

  <!-- set by aircraft/jsbsim_autopilot.py: commands at the law rate, the rest once at
       engagement; gain/* and trim/* are named after AutopilotGains' and Trim's fields -->
  <property value="0">harness/ap/engaged</property>
  <property value="3">harness/ap/frames-per-step</property>
  <property value="0.025">harness/ap/dt-s</property>
  <property value="0">harness/ap/turn-rate-cmd-rad_sec</property>
  <property value="0">harness/ap/airspeed-cmd-mps</property>
  <property value="0">harness/ap/altitude-ref-m</property>
  <property value="0">harness/ap/command-epoch</property>
  <property value="0">harness/ap/trim/aileron</property>
  <property value="0">harness/ap/trim/elevator</property>
  <property value="0">harness/ap/trim/rudder</property>
  <property value="0">harness/ap/trim/throttle</property>
  <property value="0">harness/ap/trim/pitch_rad</property>
  <property value="0.5">harness/ap/gain/bank_max_rad</property>
  <property value="1">harness/ap/gain/bank_rate_max_rad_s</property>
  <property value="0">harness/ap/gain/turn_ki</property>
  <property value="0">harness/ap/gain/roll_kp</property>
  <property value="0">harness/ap/gain/roll_ki</property>
  <property value="0">harness/ap/gain/roll_kd</property>
  <property value="0">harness/ap/gain/pitch_kp</property>
  <property value="0">harness/ap/gain/pitch_kd</property>
  <property value="0.2">harness/ap/gain/pitch_max_rad</property>
  <property value="0">harness/ap/gain/altitude_kp</property>
  <property value="0">harness/ap/gain/altitude_ki</property>
  <property value="0">harness/ap/gain/airspeed_kp</property>
  <property value="0">harness/ap/gain/airspeed_ki</property>
  <property value="0">harness/ap/gain/yaw_kr</property>
  <!-- A component named by a property path owns that property (JSBSim ties it
       to the component's output), so the state, the rate-limited bank command and
       the integrators, is whatever the component computed last, 0 before its first
       run; so are the clock's phase and harness/ap/bank-limited-steps, the count of
       autopilot steps on which the bank or bank-rate limit cut the demanded bank. -->

  <channel name="clock" execute="harness/ap/engaged">
    <!-- the bank monitor, every frame (not an autopilot step): frames with |bank| above
         the bank limit, and the largest |bank| since the harness last wrote a command
         (it writes a new command-epoch with each) -->
    <fcs_function name="harness/ap/bank-over-limit-frames">
      <function>
        <sum>
          <p>harness/ap/bank-over-limit-frames</p>
          <gt><abs><p>attitude/phi-rad</p></abs><p>harness/ap/gain/bank_max_rad</p></gt>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/bank-peak-rad">
      <function>
        <ifthen>
          <eq><p>harness/ap/command-epoch</p><p>harness/ap/epoch-seen</p></eq>
          <max><p>harness/ap/bank-peak-rad</p><abs><p>attitude/phi-rad</p></abs></max>
          <abs><p>attitude/phi-rad</p></abs>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/epoch-seen">
      <function><p>harness/ap/command-epoch</p></function>
    </fcs_function>
    <fcs_function name="harness/ap/due">
      <function><eq><p>harness/ap/phase</p><v>0</v></eq></function>
    </fcs_function>
    <fcs_function name="harness/ap/phase">
      <function>
        <ifthen>
          <ge><p>harness/ap/phase</p><difference><p>harness/ap/frames-per-step</p><v>1</v></difference></ge>
          <v>0</v>
          <sum><p>harness/ap/phase</p><v>1</v></sum>
        </ifthen>
      </function>
    </fcs_function>
  </channel>

  <channel name="autopilot" execute="harness/ap/due">
    <!-- V = max(airspeed, 1): guards the divisions -->
    <fcs_function name="harness/ap/airspeed-guarded-mps">
      <function><max><product><p>velocities/vt-fps</p><v>0.3048</v></product><v>1</v></max></function>
    </fcs_function>

    <!-- bank_from_turn_rate; psi' = (q sin(phi) + r cos(phi)) / cos(theta), psi'_c = -u -->
    <fcs_function name="harness/ap/turn-integral-next">
      <function>
        <sum>
          <p>harness/ap/turn-integral</p>
          <product>
            <difference>
              <product><v>-1</v><p>harness/ap/turn-rate-cmd-rad_sec</p></product>
              <quotient>
                <sum>
                  <product><p>velocities/q-rad_sec</p><sin><p>attitude/phi-rad</p></sin></product>
                  <product><p>velocities/r-rad_sec</p><cos><p>attitude/phi-rad</p></cos></product>
                </sum>
                <cos><p>attitude/theta-rad</p></cos>
              </quotient>
            </difference>
            <p>harness/ap/dt-s</p>
          </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/bank-demanded-rad">
      <function>
        <sum>
          <atan>
            <quotient>
              <product><product><v>-1</v><p>harness/ap/turn-rate-cmd-rad_sec</p></product><p>harness/ap/airspeed-guarded-mps</p></product>
              <v>9.80665</v>
            </quotient>
          </atan>
          <product><p>harness/ap/gain/turn_ki</p><p>harness/ap/turn-integral-next</p></product>
        </sum>
      </function>
    </fcs_function>
    <!-- within the bank limit, then within one step of the bank-rate limit of the last command -->
    <fcs_function name="harness/ap/bank-cmd-rad">
      <function>
        <min>
          <max>
            <min>
              <max><p>harness/ap/bank-demanded-rad</p><product><v>-1</v><p>harness/ap/gain/bank_max_rad</p></product></max>
              <p>harness/ap/gain/bank_max_rad</p>
            </min>
            <difference><p>harness/ap/bank-cmd-rad</p><product><p>harness/ap/gain/bank_rate_max_rad_s</p><p>harness/ap/dt-s</p></product></difference>
          </max>
          <sum><p>harness/ap/bank-cmd-rad</p><product><p>harness/ap/gain/bank_rate_max_rad_s</p><p>harness/ap/dt-s</p></product></sum>
        </min>
      </function>
    </fcs_function>
    <!-- where a limit cut the demand the integral holds -->
    <fcs_function name="harness/ap/turn-integral">
      <function>
        <ifthen>
          <nq><p>harness/ap/bank-cmd-rad</p><p>harness/ap/bank-demanded-rad</p></nq>
          <p>harness/ap/turn-integral</p>
          <p>harness/ap/turn-integral-next</p>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/bank-limited-steps">
      <function>
        <sum>
          <p>harness/ap/bank-limited-steps</p>
          <nq><p>harness/ap/bank-cmd-rad</p><p>harness/ap/bank-demanded-rad</p></nq>
        </sum>
      </function>
    </fcs_function>

    <!-- pitch_from_altitude: PI about trim pitch, no integration into the pitch limit -->
    <fcs_function name="harness/ap/altitude-error-m">
      <function><difference><p>harness/ap/altitude-ref-m</p><product><p>position/h-sl-ft</p><v>0.3048</v></product></difference></function>
    </fcs_function>
    <fcs_function name="harness/ap/altitude-integral-next">
      <function><sum><p>harness/ap/altitude-integral</p><product><p>harness/ap/altitude-error-m</p><p>harness/ap/dt-s</p></product></sum></function>
    </fcs_function>
    <fcs_function name="harness/ap/pitch-raw-rad">
      <function>
        <sum>
          <product><p>harness/ap/gain/altitude_kp</p><p>harness/ap/altitude-error-m</p></product>
          <product><p>harness/ap/gain/altitude_ki</p><p>harness/ap/altitude-integral-next</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/pitch-deviation-rad">
      <function>
        <min>
          <max><p>harness/ap/pitch-raw-rad</p><product><v>-1</v><p>harness/ap/gain/pitch_max_rad</p></product></max>
          <p>harness/ap/gain/pitch_max_rad</p>
        </min>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/altitude-integral">
      <function>
        <ifthen>
          <eq><p>harness/ap/pitch-deviation-rad</p><p>harness/ap/pitch-raw-rad</p></eq>
          <p>harness/ap/altitude-integral-next</p>
          <p>harness/ap/altitude-integral</p>
        </ifthen>
      </function>
    </fcs_function>

    <!-- aileron_from_roll: PI on bank error, damping on p, anti-windup -->
    <fcs_function name="harness/ap/bank-error-rad">
      <function><difference><p>harness/ap/bank-cmd-rad</p><p>attitude/phi-rad</p></difference></function>
    </fcs_function>
    <fcs_function name="harness/ap/roll-integral-next">
      <function><sum><p>harness/ap/roll-integral</p><product><p>harness/ap/bank-error-rad</p><p>harness/ap/dt-s</p></product></sum></function>
    </fcs_function>
    <fcs_function name="harness/ap/aileron-raw">
      <function>
        <difference>
          <sum>
            <p>harness/ap/trim/aileron</p>
            <product><p>harness/ap/gain/roll_kp</p><p>harness/ap/bank-error-rad</p></product>
            <product><p>harness/ap/gain/roll_ki</p><p>harness/ap/roll-integral-next</p></product>
          </sum>
          <product><p>harness/ap/gain/roll_kd</p><p>velocities/p-rad_sec</p></product>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/aileron">
      <function><min><max><p>harness/ap/aileron-raw</p><v>-1</v></max><v>1</v></min></function>
      <output>fcs/aileron-cmd-norm</output>
    </fcs_function>
    <fcs_function name="harness/ap/roll-integral">
      <function>
        <ifthen>
          <eq><p>harness/ap/aileron</p><p>harness/ap/aileron-raw</p></eq>
          <p>harness/ap/roll-integral-next</p>
          <p>harness/ap/roll-integral</p>
        </ifthen>
      </function>
    </fcs_function>

    <!-- elevator_from_pitch: PD (positive elevator is nose down) -->
    <fcs_function name="harness/ap/elevator">
      <function>
        <min>
          <max>
            <sum>
              <difference>
                <p>harness/ap/trim/elevator</p>
                <product>
                  <p>harness/ap/gain/pitch_kp</p>
                  <difference>
                    <sum><p>harness/ap/trim/pitch_rad</p><p>harness/ap/pitch-deviation-rad</p></sum>
                    <p>attitude/theta-rad</p>
                  </difference>
                </product>
              </difference>
              <product><p>harness/ap/gain/pitch_kd</p><p>velocities/q-rad_sec</p></product>
            </sum>
            <v>-1</v>
          </max>
          <v>1</v>
        </min>
      </function>
      <output>fcs/elevator-cmd-norm</output>
    </fcs_function>

    <!-- throttle_from_airspeed: PI with anti-windup -->
    <fcs_function name="harness/ap/airspeed-error-mps">
      <function><difference><p>harness/ap/airspeed-cmd-mps</p><product><p>velocities/vt-fps</p><v>0.3048</v></product></difference></function>
    </fcs_function>
    <fcs_function name="harness/ap/airspeed-integral-next">
      <function><sum><p>harness/ap/airspeed-integral</p><product><p>harness/ap/airspeed-error-mps</p><p>harness/ap/dt-s</p></product></sum></function>
    </fcs_function>
    <fcs_function name="harness/ap/throttle-raw">
      <function>
        <sum>
          <p>harness/ap/trim/throttle</p>
          <product><p>harness/ap/gain/airspeed_kp</p><p>harness/ap/airspeed-error-mps</p></product>
          <product><p>harness/ap/gain/airspeed_ki</p><p>harness/ap/airspeed-integral-next</p></product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="harness/ap/throttle">
      <function><min><max><p>harness/ap/throttle-raw</p><v>0</v></max><v>1</v></min></function>
      <output>fcs/throttle-cmd-norm</output>
    </fcs_function>
    <fcs_function name="harness/ap/airspeed-integral">
      <function>
        <ifthen>
          <eq><p>harness/ap/throttle</p><p>harness/ap/throttle-raw</p></eq>
          <p>harness/ap/airspeed-integral-next</p>
          <p>harness/ap/airspeed-integral</p>
        </ifthen>
      </function>
    </fcs_function>

    <!-- rudder_from_yaw_rate: damp r about the coordinated-turn yaw rate g sin(phi) / V -->
    <fcs_function name="harness/ap/rudder">
      <function>
        <min>
          <max>
            <sum>
              <p>harness/ap/trim/rudder</p>
              <product>
                <p>harness/ap/gain/yaw_kr</p>
                <difference>
                  <p>velocities/r-rad_sec</p>
                  <quotient>
                    <product><v>9.80665</v><sin><p>attitude/phi-rad</p></sin></product>
                    <p>harness/ap/airspeed-guarded-mps</p>
                  </quotient>
                </difference>
              </product>
            </sum>
            <v>-1</v>
          </max>
          <v>1</v>
        </min>
      </function>
      <output>fcs/rudder-cmd-norm</output>
    </fcs_function>
  </channel>
</system>
