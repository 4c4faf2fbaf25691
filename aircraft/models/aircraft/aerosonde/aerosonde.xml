<?xml version="1.0"?>
<?xml-stylesheet type="text/xsl" href="http://jsbsim.sourceforge.net/JSBSim.xsl"?>
<fdm_config name="aerosonde" version="2.0" release="ALPHA"
    xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author> Deconfliction-harness project (model written for this project) </author>
    <filecreationdate> 2026-12-12 </filecreationdate>
    <version> 1.0 </version>
    <description> Aerosonde-class small fixed-wing UAV: 13.5 kg, 2.9 m span,
      pusher propeller, cruise about 25 m/s. </description>
    <reference refID="BeardMcLain2012"
               author="R. W. Beard and T. W. McLain"
               title="Small Unmanned Aircraft: Theory and Practice, Princeton University Press, 2012, Appendix E (Aerosonde parameters)"
               date="2012"/>
    <reference refID="BeardMcLainSupplement"
               author="T. W. McLain (with R. W. Beard)"
               title="Small Unmanned Aircraft: Theory and Practice, updated supplement: propeller thrust and torque model (D_prop, C_T(J), C_Q(J))"
               date="2012-2019"/>
    <note>
      Every aerodynamic, mass and inertia number below is the book's Appendix E
      value (SI), unconverted; JSBSim converts the unit attributes.  The
      numbers were cross-checked against several independent public
      transcriptions of Appendix E (MATLAB / Python / C++ parameter files):
      all agree with the values used here.  Note that the book's later
      updated supplement (mavsim parameter files) replaced the whole
      aerodynamic set (e.g. C_L_0 = 0.23, C_L_alpha = 5.61, C_m_alpha = -2.74,
      C_m_q = -38.21, C_L_delta_e = +0.13, C_m_delta_e = -0.99, C_D_p = 0,
      C_Y_delta_r = +0.19, C_n_delta_r = -0.069, ...); this model keeps the
      2012 Appendix E set (the published, citable one), and takes only the propeller from the
      supplement.

      Book model implemented (body axes, alpha, beta in rad, rates in rad/s):
        C_L = (1 - sigma) (C_L0 + C_La alpha) + sigma 2 sign(a) sin^2(a) cos(a)
              + C_L_de de                       (C_L_q = 0)
        sigma(a) = (1 + e^(-M(a - a0)) + e^(M(a + a0)))
                   / ((1 + e^(-M(a - a0))) (1 + e^(M(a + a0)))),  M = 50, a0 = 0.4712
        C_D = C_D_p + (C_L0 + C_La alpha)^2 / (pi e AR)  (C_D_q = C_D_de = 0)
        C_m = C_m0 + C_ma alpha + C_mq c/(2V) q + C_m_de de
        C_Y = C_Yb beta + C_Y_dr dr              (C_Y_p = C_Y_r = C_Y_da = 0)
        C_l = C_lb beta + C_lp b/(2V) p + C_lr b/(2V) r + C_l_da da + C_l_dr dr
        C_n = C_nb beta + C_np b/(2V) p + C_nr b/(2V) r + C_n_da da + C_n_dr dr
      with de = fcs/elevator-pos-rad, da = fcs/left-aileron-pos-rad,
      dr = fcs/rudder-pos-rad.  AR = b^2/S = 15.245, pi e AR = 43.103.
      The linear C_D0 = 0.03, C_D_alpha = 0.30 of Appendix E are not used:
      the book's nonlinear simulation uses the C_D_p + induced-drag form.
      Aerodynamic reference point = CG (the book's derivatives are about the
      CG); thrust acts on the body x axis through the CG as in the book.

      Sign conventions, the same as the bundled c172p (measured on both
      with +0.1 command steps from trim): positive
      fcs/elevator-cmd-norm = trailing edge down = nose down (q &lt; 0,
      C_m_de &lt; 0); positive fcs/aileron-cmd-norm = left aileron down = roll
      right (p &gt; 0, C_l_da &gt; 0); positive fcs/rudder-cmd-norm = nose left
      (r &lt; 0, C_n_dr &lt; 0).  These coincide with the book's own definitions
      of de, da, dr, so its coefficients are used without sign changes.
      Inertia: JSBSim's body tensor is the book's [Jx 0 -Jxz; 0 Jy 0;
      -Jxz 0 Jz] (checked: a pure roll rate p gives qdot = -Jxz p^2/Jy);
      the property inertia/ixz-slugs_ft2 reports the tensor element -Jxz.

      Places where this model deviates from the book, and why:
       1. Post-stall drag.  The book's parabolic drag is an attached-flow
          form: it is only ~0.13 at the stall angle and is not symmetric in
          alpha (2.9 tail-first).  The drag is blended with the book's own
          stall sigma towards a flat plate,
          C_D = (1 - sigma) C_D,book + sigma (C_D_p + 2 sin^2 alpha), so that a
          deep stall, spin or tumble after an upset dissipates energy
          physically.  For |alpha| &lt; 0.29 rad (16.6 deg, i.e. level flight
          from 18 m/s up) sigma &lt; 1e-4 and the drag is the book's; just
          below the stall (alpha = 0.40 rad) it is 5 % above the book's.
       2. Forces are applied in JSBSim's wind axes (DRAG, SIDE, LIFT); the
          book applies lift and drag in the stability frame and side force in
          body y.  The two coincide at zero sideslip and differ by terms of
          order D sin(beta) otherwise.
       3. Propulsion.  JSBSim's constant-power electric engine (1200 W, the
          real Aerosonde's engine power) drives the supplement's propeller;
          the supplement's brushless-motor voltage model is not used, so the
          throttle is the shaft-power fraction (engine/aerosonde_motor.xml).
          Below 2000 rpm the motor is torque limited (flight_control,
          channel Throttle) because JSBSim's propeller is singular when
          power is applied at 0 rpm (see there); above 2000 rpm, i.e. in all
          flight, this has no effect.  The propeller's ixx is 3x its physical
          value so that the trim's rpm iteration converges (see
          engine/aerosonde_prop.xml).
       4. Propeller moments cancelled.  The 2012 book's propulsion is thrust
          only, along body x through the CG (its Aerosonde has k_Tp = 0 and
          no gyroscopic term).  JSBSim adds the propeller's reaction torque
          and gyroscopic moments; they are cancelled exactly (same frame)
          by the ROLL/PITCH/YAW functions *_prop_cancel, which subtract
          moments/{l,m,n}-prop-lbsft.  Why: (a) fidelity to Appendix E,
          (b) even the 2e-4 ft lbf gyroscopic yaw moment caused by the
          Earth's rotation acting on the prop's angular momentum exceeds
          the trim's rdot tolerance and, with this data set's lateral control
          coupling (item 5), made the full trim fail, and (c) the raised
          prop ixx then cannot reach the airframe.  Consequence: no roll
          trim is needed in level flight and left and right turns are
          symmetric.
       5. Rudder-to-aileron interconnect (FCS channel Roll, gain -1.2224 on
          the rudder position).  In Appendix E the rudder is a stronger roll
          control than the ailerons (C_l_delta_r = 0.105 &gt; C_l_delta_a =
          0.08) and the ailerons a stronger yaw control than the rudder
          (C_n_delta_a = 0.06 &gt; |C_n_delta_r| = 0.032).  JSBSim's full
          trim solves pdot with the aileron and rdot with the rudder one
          axis at a time; with these derivatives that iteration multiplies
          any lateral residual by ~5 per sweep, and do_simple_trim failed
          (aileron and rudder driven to their stops) at most latitudes and
          headings.  The interconnect removes the rudder command's roll
          acceleration (gain -(Jz C_l_dr + Jxz C_n_dr)/(Jz C_l_da + Jxz C_n_da)),
          which makes the iteration converge in one sweep.  The aileron
          command and all aerodynamic coefficients are untouched;
          fcs/left-aileron-pos-rad (the book's delta_a) includes the
          interconnect term.  Side effect: a rudder command now also moves
          the ailerons (-1.22 x), and, through C_n_delta_a, yaws about 6x
          more than the rudder alone would.
       6. Control-surface limits are not in Appendix E: elevator +-25 deg,
          aileron +-20 deg, rudder +-20 deg were chosen; surfaces move
          instantly (no actuator model), as in the book.
       7. Geometry that the book does not give (positions of the propeller and
          of the ground contact points, contact stiffness/damping) is
          estimated for a 1.7 m long Aerosonde pod with belly skids; the book
          has no ground model.  The contacts are for ground impact and
          resting; the model does not take off from the ground (the real
          Aerosonde was launched from a car roof): start it in the air.
       8. alphalimits -0.20 .. 0.45 rad bound only the trim's alpha search
          (JSBSim's default -5 .. 20 deg would stop level trims near
          16.5 m/s); they do not clip the aerodynamics.
       9. Observed inconsistencies kept as published: C_L_delta_e = -0.36
          (a conventional aft tail would give C_L_de &gt; 0 for a trailing-edge
          down elevator when C_m_de &lt; 0) and C_Y_delta_r = -0.17 (opposite in
          sign to C_n_delta_r for an aft fin; the supplement uses +0.19).  Both
          are second-order terms and are used exactly as in Appendix E.

      Measured (check script, 1000 m): level trim 16.5 - 40 m/s, stall
      (1 g) 15.7 m/s (CLmax 1.76 incl. trim elevator, alpha 23.7 deg),
      25 m/s: alpha 6.0 deg, elevator -7.2 deg, throttle 0.263; static
      margin 0.110 c; phugoid T 11.9 s zeta 0.055, short period 3.6 rad/s
      zeta 0.34, dutch roll 9.2 rad/s zeta 0.38, roll mode 0.10 s, spiral
      practically neutral (time constant ~400 s).
    </note>
  </fileheader>

  <!-- Structural frame: x aft from the nose, y right, z up, metres. -->
  <metrics>
    <wingarea unit="M2"> 0.55 </wingarea>
    <wingspan unit="M"> 2.8956 </wingspan>
    <chord unit="M"> 0.18994 </chord>
    <location name="AERORP" unit="M">
      <x> 0.60 </x>
      <y> 0.00 </y>
      <z> 0.00 </z>
    </location>
    <location name="EYEPOINT" unit="M">
      <x> 0.15 </x>
      <y> 0.00 </y>
      <z> 0.05 </z>
    </location>
    <location name="VRP" unit="M">
      <x> 0.60 </x>
      <y> 0.00 </y>
      <z> 0.00 </z>
    </location>
  </metrics>

  <!-- Book: Jx, Jy, Jz, Jxz with J = [Jx 0 -Jxz; 0 Jy 0; -Jxz 0 Jz] and
       Jxz = +integral(x z dm) = 0.1204.  With
       negated_crossproduct_inertia="false" JSBSim takes ixz as that product
       itself (+0.1204) and builds the same tensor (checked: a pure roll rate
       p gives qdot = -Jxz p^2 / Jy). -->
  <mass_balance negated_crossproduct_inertia="false">
    <ixx unit="KG*M2"> 0.8244 </ixx>
    <iyy unit="KG*M2"> 1.135 </iyy>
    <izz unit="KG*M2"> 1.759 </izz>
    <ixy unit="KG*M2"> 0.0 </ixy>
    <ixz unit="KG*M2"> 0.1204 </ixz>
    <iyz unit="KG*M2"> 0.0 </iyz>
    <!-- Electric: no fuel; the whole 13.5 kg is empty weight. -->
    <emptywt unit="KG"> 13.5 </emptywt>
    <location name="CG" unit="M">
      <x> 0.60 </x>
      <y> 0.00 </y>
      <z> 0.00 </z>
    </location>
  </mass_balance>

  <!-- Belly-landing UAV: skids and hard points only, no wheels.  Stiffness
       gives ~1-2 cm static deflection under 132 N; damping is near critical
       for the effective mass each point sees, and is kept low enough that the
       explicit integration at dt = 1/120 s stays stable on hard impacts. -->
  <ground_reactions>
    <contact type="STRUCTURE" name="NOSE_SKID">
      <location unit="M"> <x> 0.10 </x> <y> 0.00 </y> <z> -0.12 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 3000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 120 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_BELLY_SKID">
      <location unit="M"> <x> 0.68 </x> <y> -0.12 </y> <z> -0.12 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 150 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_BELLY_SKID">
      <location unit="M"> <x> 0.68 </x> <y> 0.12 </y> <z> -0.12 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 150 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 1.65 </x> <y> 0.00 </y> <z> -0.08 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 2000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 60 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_WING_TIP">
      <location unit="M"> <x> 0.62 </x> <y> -1.4478 </y> <z> 0.05 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 1500 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 25 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_WING_TIP">
      <location unit="M"> <x> 0.62 </x> <y> 1.4478 </y> <z> 0.05 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 1500 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 25 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TOP">
      <location unit="M"> <x> 0.60 </x> <y> 0.00 </y> <z> 0.15 </z> </location>
      <static_friction> 0.5 </static_friction>
      <dynamic_friction> 0.4 </dynamic_friction>
      <spring_coeff unit="N/M"> 3000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 100 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="aerosonde_motor">
      <thruster file="aerosonde_prop">
        <!-- Pusher at the back of the pod, on the body x axis through the CG. -->
        <location unit="M"> <x> 1.00 </x> <y> 0.00 </y> <z> 0.00 </z> </location>
        <orient unit="DEG"> <roll> 0.0 </roll> <pitch> 0.0 </pitch> <yaw> 0.0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0.0 </p_factor>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="FCS: aerosonde">
    <channel name="Pitch">
      <summer name="Pitch Trim Sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
      </summer>
      <aerosurface_scale name="Elevator Control">
        <input>fcs/pitch-trim-sum</input>
        <range> <min>-0.43633</min> <max>0.43633</max> </range>  <!-- +-25 deg -->
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Elevator Position Normalized">
        <input>fcs/elevator-pos-rad</input>
        <domain> <min>-0.43633</min> <max>0.43633</max> </domain>
        <range> <min>-1</min> <max>1</max> </range>
        <output>fcs/elevator-pos-norm</output>
      </aerosurface_scale>
    </channel>

    <channel name="Yaw">
      <summer name="Yaw Trim Sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
      </summer>
      <aerosurface_scale name="Rudder Control">
        <input>fcs/yaw-trim-sum</input>
        <range> <min>-0.34907</min> <max>0.34907</max> </range>  <!-- +-20 deg -->
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Rudder Position Normalized">
        <input>fcs/rudder-pos-rad</input>
        <domain> <min>-0.34907</min> <max>0.34907</max> </domain>
        <range> <min>-1</min> <max>1</max> </range>
        <output>fcs/rudder-pos-norm</output>
      </aerosurface_scale>
    </channel>

    <!-- Roll.  left-aileron-pos-rad (the book's delta_a) =
         20 deg * clip(aileron-cmd + roll-trim, -1, 1) + RAI * rudder-pos-rad,
         total clipped to +-20 deg.  RAI is a rudder-to-aileron interconnect:
         the book's rudder rolls more than its ailerons do (C_l_delta_r =
         0.105 > C_l_delta_a = 0.08) and its ailerons yaw more than its rudder
         (C_n_delta_a = 0.06 > |C_n_delta_r| = 0.032).  JSBSim's trim solves
         pdot with the aileron and rdot with the rudder one axis at a time;
         with the raw book surfaces that iteration multiplies any lateral
         residual by ~5 per sweep and the full trim fails (saturated aileron
         and rudder).  RAI = -(Jz C_l_dr + Jxz C_n_dr)/(Jz C_l_da + Jxz C_n_da)
         = -1.2224 makes the rudder command produce no roll acceleration, so the
         lateral trim becomes triangular and converges in one sweep; the
         aileron command is untouched. -->
    <channel name="Roll">
      <summer name="Roll Trim Sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
      </summer>
      <pure_gain name="Rudder Aileron Interconnect">
        <input>fcs/yaw-trim-sum</input>
        <gain>-1.2224</gain>
      </pure_gain>
      <summer name="Aileron Sum">
        <input>fcs/roll-trim-sum</input>
        <input>fcs/rudder-aileron-interconnect</input>
        <clipto> <min>-1</min> <max>1</max> </clipto>
      </summer>
      <aerosurface_scale name="Left Aileron Control">
        <input>fcs/aileron-sum</input>
        <range> <min>-0.34907</min> <max>0.34907</max> </range>  <!-- +-20 deg -->
        <output>fcs/left-aileron-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Right Aileron Control">
        <input>fcs/aileron-sum</input>
        <range> <min>0.34907</min> <max>-0.34907</max> </range>
        <output>fcs/right-aileron-pos-rad</output>
      </aerosurface_scale>
      <aerosurface_scale name="Left Aileron Position Normalized">
        <input>fcs/left-aileron-pos-rad</input>
        <domain> <min>-0.34907</min> <max>0.34907</max> </domain>
        <range> <min>-1</min> <max>1</max> </range>
        <output>fcs/left-aileron-pos-norm</output>
      </aerosurface_scale>
      <aerosurface_scale name="Right Aileron Position Normalized">
        <input>fcs/right-aileron-pos-rad</input>
        <domain> <min>-0.34907</min> <max>0.34907</max> </domain>
        <range> <min>-1</min> <max>1</max> </range>
        <output>fcs/right-aileron-pos-norm</output>
      </aerosurface_scale>
    </channel>

    <!-- throttle-pos-norm (read by the engine: shaft power fraction) =
         clip(throttle-cmd-norm, 0, 1) * min(1, max(1e-5, rpm / 2000)).
         The second factor is a motor torque (current) limit: below 2000 rpm
         the motor gives at most 1200 W / 209 rad/s = 5.7 N m instead of
         constant power.  It equals 1 whenever the prop turns faster than
         2000 rpm, i.e. in all flight above ~12 m/s even windmilling at zero
         throttle, so it never changes flight behaviour; it only removes
         JSBSim's singular start-up (reaction torque = power / max(0.01, omega)
         and d(omega)/dt = power / (ixx * 1 rad/s) at omega = 0), which
         otherwise (measured) hits the airframe with a 36,000 N m roll torque
         in the first step and sends the state to NaN within 0.2 s, and keeps
         the trim's rpm iteration (dt = 0.5 s) from ever settling. -->
    <channel name="Throttle">
      <pure_gain name="Throttle Command Clip">
        <input>fcs/throttle-cmd-norm</input>
        <gain>1.0</gain>
        <clipto> <min>0</min> <max>1</max> </clipto>
      </pure_gain>
      <fcs_function name="Motor Torque Limit">
        <function>
          <min>
            <value>1.0</value>
            <max>
              <value>1.0e-5</value>
              <quotient>
                <property>propulsion/engine/propeller-rpm</property>
                <value>2000.0</value>
              </quotient>
            </max>
          </min>
        </function>
      </fcs_function>
      <fcs_function name="Throttle Position">
        <function>
          <product>
            <property>fcs/throttle-command-clip</property>
            <property>fcs/motor-torque-limit</property>
          </product>
        </function>
        <clipto> <min>0</min> <max>1</max> </clipto>
        <output>fcs/throttle-pos-norm</output>
      </fcs_function>
    </channel>
  </flight_control>

  <aerodynamics>

    <!-- Used by JSBSim only as the trim's alpha search bounds (default
         -5..20 deg would stop the trim near 16 m/s): up to just below the
         book's stall break alpha0 = 0.4712 rad. -->
    <alphalimits unit="RAD">
      <min> -0.20 </min>
      <max> 0.45 </max>
    </alphalimits>

    <!-- Book's stall blending function sigma(alpha), M = 50, alpha0 = 0.4712 rad. -->
    <function name="aero/function/stall-sigma">
      <description>Beard and McLain eq. 4.10 blending function</description>
      <quotient>
        <sum>
          <value>1.0</value>
          <exp> <product> <value>-50.0</value>
            <difference> <property>aero/alpha-rad</property> <value>0.4712</value> </difference>
          </product> </exp>
          <exp> <product> <value>50.0</value>
            <sum> <property>aero/alpha-rad</property> <value>0.4712</value> </sum>
          </product> </exp>
        </sum>
        <product>
          <sum>
            <value>1.0</value>
            <exp> <product> <value>-50.0</value>
              <difference> <property>aero/alpha-rad</property> <value>0.4712</value> </difference>
            </product> </exp>
          </sum>
          <sum>
            <value>1.0</value>
            <exp> <product> <value>50.0</value>
              <sum> <property>aero/alpha-rad</property> <value>0.4712</value> </sum>
            </product> </exp>
          </sum>
        </product>
      </quotient>
    </function>

    <!-- Attached-flow lift C_L0 + C_L_alpha alpha (also drives the induced drag). -->
    <function name="aero/function/CL-linear">
      <sum>
        <value>0.28</value>
        <product> <value>3.45</value> <property>aero/alpha-rad</property> </product>
      </sum>
    </function>

    <!-- Flat-plate sin terms: 2 sign(a) sin^2(a) cos(a) and 2 sin^2(a). -->
    <function name="aero/function/CL-flat-plate">
      <product>
        <value>2.0</value>
        <sin><property>aero/alpha-rad</property></sin>
        <abs><sin><property>aero/alpha-rad</property></sin></abs>
        <cos><property>aero/alpha-rad</property></cos>
      </product>
    </function>

    <function name="aero/function/CL-alpha">
      <description>Book eq. 4.9: (1-sigma) (C_L0 + C_La a) + sigma 2 sign(a) sin^2 a cos a</description>
      <sum>
        <product>
          <difference> <value>1.0</value> <property>aero/function/stall-sigma</property> </difference>
          <property>aero/function/CL-linear</property>
        </product>
        <product>
          <property>aero/function/stall-sigma</property>
          <property>aero/function/CL-flat-plate</property>
        </product>
      </sum>
    </function>

    <function name="aero/function/CD-alpha">
      <description>Book eq. 4.11: C_D_p + (C_L0 + C_La a)^2/(pi e AR), blended post-stall to flat plate (deviation 1)</description>
      <sum>
        <value>0.0437</value>
        <product>
          <difference> <value>1.0</value> <property>aero/function/stall-sigma</property> </difference>
          <value>0.023200</value>  <!-- 1/(pi e AR), e = 0.9, AR = b^2/S = 15.2445 -->
          <property>aero/function/CL-linear</property>
          <property>aero/function/CL-linear</property>
        </product>
        <product>
          <property>aero/function/stall-sigma</property>
          <value>2.0</value>
          <sin><property>aero/alpha-rad</property></sin>
          <sin><property>aero/alpha-rad</property></sin>
        </product>
      </sum>
    </function>

    <axis name="DRAG">
      <function name="aero/force/drag_alpha">
        <description>Drag: C_D(alpha) (C_D_q = C_D_delta_e = 0 in the book)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/function/CD-alpha</property>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>Side force due to sideslip, C_Y_beta = -0.98</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value>-0.98</value>
        </product>
      </function>
      <function name="aero/force/side_rudder">
        <description>Side force due to rudder, C_Y_delta_r = -0.17 (C_Y_p = C_Y_r = C_Y_delta_a = 0)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.17</value>
        </product>
      </function>
    </axis>

    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift: C_L(alpha) with the book's stall blend (C_L_q = 0)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/function/CL-alpha</property>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>Lift due to elevator, C_L_delta_e = -0.36</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-0.36</value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll_prop_cancel">
        <description>Cancels the propeller's roll moment (reaction torque): the book's propulsion is thrust only (deviation 3)</description>
        <product>
          <value>-1.0</value>
          <property>moments/l-prop-lbsft</property>
        </product>
      </function>
      <function name="aero/moment/roll_beta">
        <description>C_l_beta = -0.12</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>-0.12</value>
        </product>
      </function>
      <function name="aero/moment/roll_p">
        <description>C_l_p = -0.26</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.26</value>
        </product>
      </function>
      <function name="aero/moment/roll_r">
        <description>C_l_r = 0.14</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>0.14</value>
        </product>
      </function>
      <function name="aero/moment/roll_aileron">
        <description>C_l_delta_a = 0.08</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.08</value>
        </product>
      </function>
      <function name="aero/moment/roll_rudder">
        <description>C_l_delta_r = 0.105</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>0.105</value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch_prop_cancel">
        <description>Cancels the propeller's pitch moment (gyroscopic): the book's propulsion is thrust only (deviation 3)</description>
        <product>
          <value>-1.0</value>
          <property>moments/m-prop-lbsft</property>
        </product>
      </function>
      <function name="aero/moment/pitch_0">
        <description>C_m_0 = -0.02338</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <value>-0.02338</value>
        </product>
      </function>
      <function name="aero/moment/pitch_alpha">
        <description>C_m_alpha = -0.38</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/alpha-rad</property>
          <value>-0.38</value>
        </product>
      </function>
      <function name="aero/moment/pitch_q">
        <description>C_m_q = -3.6</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>-3.6</value>
        </product>
      </function>
      <function name="aero/moment/pitch_elevator">
        <description>C_m_delta_e = -0.5</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-0.5</value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw_prop_cancel">
        <description>Cancels the propeller's yaw moment (gyroscopic): the book's propulsion is thrust only (deviation 3)</description>
        <product>
          <value>-1.0</value>
          <property>moments/n-prop-lbsft</property>
        </product>
      </function>
      <function name="aero/moment/yaw_beta">
        <description>C_n_beta = 0.25</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value>0.25</value>
        </product>
      </function>
      <function name="aero/moment/yaw_p">
        <description>C_n_p = 0.022</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>0.022</value>
        </product>
      </function>
      <function name="aero/moment/yaw_r">
        <description>C_n_r = -0.35</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value>-0.35</value>
        </product>
      </function>
      <function name="aero/moment/yaw_aileron">
        <description>C_n_delta_a = 0.06</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.06</value>
        </product>
      </function>
      <function name="aero/moment/yaw_rudder">
        <description>C_n_delta_r = -0.032</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value>-0.032</value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
