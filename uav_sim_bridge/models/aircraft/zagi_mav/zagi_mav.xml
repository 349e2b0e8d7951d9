<?xml version="1.0"?>
<!--
  zagi_mav: Zagi-class flying-wing MAV for JSBSim, authored for uav_sim_bridge.

  SOURCE OF ALL PHYSICAL DATA
    R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and
    Practice", Princeton University Press, 2012: Appendix E, Table E.1
    ("Zagi flying wing": mass, inertia, geometry, aerodynamic and propulsion
    coefficients) and the nonlinear force and moment model of Chapter 4
    (lift with the sigmoid stall blend, parabolic drag polar, linear lateral
    coefficients, simple propeller thrust model).

  CONVENTIONS (JSBSim)
    * Structural frame: x aft, y right, z up.  CG, aerodynamic reference point
      and visual reference point all at the structural origin, so the book's
      moments (taken about the CG) are applied unchanged.
    * Body frame FRD.  Aerodynamic axes: DRAG/SIDE/LIFT (wind axes; the book
      uses stability axes for lift and drag - identical at beta = 0, the
      difference is second order in beta) and ROLL/PITCH/YAW body moments.
    * Controls are the book's *virtual* deflections: the two elevons are
      represented as a virtual elevator delta_e and a virtual aileron delta_a;
      there is no rudder (fcs/rudder-cmd-norm is ignored by this model).
        fcs/elevator-cmd-norm  [-1,1] -> fcs/elevator-pos-rad = 0.35 * cmd
                               (+ = trailing edge down = nose-DOWN moment)
        fcs/aileron-cmd-norm   [-1,1] -> fcs/aileron-pos-rad  = 0.35 * cmd
                               (+ = positive rolling moment = right wing down)
        fcs/throttle-cmd-norm  [0,1]  -> fcs/throttle-pos-norm = delta_t
      (fcs/pitch-trim-cmd-norm and fcs/roll-trim-cmd-norm are added to the
      elevator/aileron commands before the +/-1 clip.)
      Deflection limits +/-0.35 rad (20 deg) on each virtual surface: an
      assumption (Table E.1 gives none).  Surfaces are ideal (no actuator
      lag), as in the book.
    * Thrust: the book's simple propeller model
        T = 1/2 rho S_prop C_prop ((k_motor delta_t)^2 - Va^2)   [N]
      with S_prop = 0.0314 m^2, C_prop = 1, k_motor = 20 m/s, applied at the
      CG along body +x as an external force (external_reactions/thrust).  The
      propeller torque is zero for the Zagi (k_Tp = k_Omega = 0).  As
      published, the model gives a windmilling drag 1/2 rho S_prop Va^2 at
      delta_t = 0 and zero thrust at full throttle at Va = 20 m/s.

  IMPLEMENTED AS PUBLISHED
    CL(alpha) = (1-sigma) (CL0 + CLa alpha) + sigma (2 sign(alpha) sin^2 alpha cos alpha)
    sigma(alpha) = (1 + e^{-M(alpha-a0)} + e^{M(alpha+a0)}) /
                   ((1 + e^{-M(alpha-a0)}) (1 + e^{M(alpha+a0)})),  M = 50, a0 = 0.4712
    CD(alpha) = CDp + (CL0 + CLa alpha)^2 / (pi e AR),   AR = b^2/S = 7.8146, e = 0.9
    CL  = CL(alpha) + CLq c/(2Va) q + CLde de
    CD  = CD(alpha) + CDq c/(2Va) q + CDde de        (CDde de linear, as published)
    CY  = CY0 + CYb beta + CYp b/(2Va) p + CYr b/(2Va) r + CYda da
    Cl  = Cl0 + Clb beta + Clp b/(2Va) p + Clr b/(2Va) r + Clda da
    Cm  = Cm0 + Cma alpha + Cmq c/(2Va) q + Cmde de
    Cn  = Cn0 + Cnb beta + Cnp b/(2Va) p + Cnr b/(2Va) r + Cnda da
    CD0 = 0.01631 and CDa = 0.2108 of Table E.1 belong to the book's linear
    drag model and are not used: the nonlinear CDp + induced-drag polar is.

  NOTES ON THE PUBLISHED DATA (read before changing anything)
    * Trim at 15 m/s, 588 m MSL (the uav_sim_bridge default origin + 100 m):
      alpha = 0.128 rad (7.4 deg), de = -0.296 rad, delta_t = 0.57.
      The large nose-up elevator follows from Cm0 < 0 and Cma = -0.5675.
    * With the linear CDde de term and that elevator the aerodynamic drag
      coefficient at trim is NEGATIVE (about -0.05); the propeller model's
      windmilling term balances it, so the complete published model trims.
      Replacing CDde de by CDde |de| (more plausible physically) would leave
      the aircraft unable to hold 15 m/s even at full throttle (drag about
      4.3 N against 3.2 N maximum thrust), so the published form is kept.
    * With +/-0.35 rad surfaces the level-flight envelope near 500 m MSL is
      about 13.8 m/s (elevator limit) to 21 m/s (throttle limit).  Raising
      the limits in the two aerosurface_scale components to +/-0.45 rad
      brings the minimum down to about 12 m/s.
    * DEVIATION (the only one): Cn_beta.  The published Cn_beta = 0.00040 is
      smaller than the yawing moment brought in by the aileron that holds a
      bank (Cn_da Cl_b / Cl_da = 0.00056): the effective directional
      stability with the bank held is negative.  The book model would need
      about 20 deg of sideslip in a 30 deg bank turn, a stiff bank hold makes
      it diverge in yaw (we saw beta > 40 deg), and with the baseline
      heading/bank autopilot the linearised lateral loop has a real
      eigenvalue of +0.14 1/s.  Cn_beta is raised to 0.005 (YAW axis below),
      which gives a closed-loop Dutch roll of -0.47 +/- 1.18j (zeta ~ 0.37)
      and < 1 deg of sideslip in a 30 deg bank turn.  It stands in for the
      winglets / fins real Zagi wings carry.  Open loop the spiral mode
      becomes mildly divergent (+0.05 1/s, time to double ~13 s), which the
      autopilot handles.  All other Table E.1 numbers are used unchanged.
-->
<fdm_config name="zagi_mav" version="2.0" release="ALPHA">

  <fileheader>
    <author>uav_sim_bridge (UAV-team control stack)</author>
    <filecreationdate>2025-01-01</filecreationdate>
    <version>1.0</version>
    <description>Zagi flying-wing MAV (Beard and McLain 2012, App. E, Table E.1)</description>
    <reference refID="BeardMcLain2012"
               author="R. W. Beard and T. W. McLain"
               title="Small Unmanned Aircraft: Theory and Practice, Appendix E, Table E.1"
               date="2012"/>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.2589 </wingarea>
    <wingspan unit="M"> 1.4224 </wingspan>
    <chord unit="M"> 0.3302 </chord>
    <location name="AERORP" unit="M">
      <x> 0 </x> <y> 0 </y> <z> 0 </z>
    </location>
    <location name="EYEPOINT" unit="M">
      <x> 0 </x> <y> 0 </y> <z> 0 </z>
    </location>
    <location name="VRP" unit="M">
      <x> 0 </x> <y> 0 </y> <z> 0 </z>
    </location>
  </metrics>

  <!-- Table E.1: m, Jx, Jy, Jz, Jxz.  Beard's Jxz is the integral of x z dm
       and his inertia tensor is J = [Jx 0 -Jxz; 0 Jy 0; -Jxz 0 Jz] .
       With negated_crossproduct_inertia="false" JSBSim reads ixz as that
       integral and builds the same tensor (checked: with a pure rolling
       moment JSBSim's rdot matches J^-1 [l 0 n] of the book).  With the
       attribute "true" (JSBSim's default) the sign would have to be flipped. -->
  <mass_balance negated_crossproduct_inertia="false">
    <ixx unit="KG*M2"> 0.1147 </ixx>
    <iyy unit="KG*M2"> 0.0576 </iyy>
    <izz unit="KG*M2"> 0.1712 </izz>
    <ixz unit="KG*M2"> 0.0015 </ixz>
    <emptywt unit="KG"> 1.56 </emptywt>
    <location name="CG" unit="M">
      <x> 0 </x> <y> 0 </y> <z> 0 </z>
    </location>
  </mass_balance>

  <!-- Three skid contacts (nose, wing tips) so that JSBSim accepts the model
       and the airframe can rest on / strike the ground.  Not tuned for
       take-off or landing (the Zagi is hand launched). -->
  <ground_reactions>
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> -0.30 </x> <y> 0 </y> <z> -0.05 </z> </location>
      <static_friction> 0.6 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 600 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 40 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_WING_TIP">
      <location unit="M"> <x> 0.25 </x> <y> -0.71 </y> <z> -0.03 </z> </location>
      <static_friction> 0.6 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 600 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 40 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_WING_TIP">
      <location unit="M"> <x> 0.25 </x> <y> 0.71 </y> <z> -0.03 </z> </location>
      <static_friction> 0.6 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 600 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 40 </damping_coeff>
    </contact>
  </ground_reactions>

  <!-- Thrust (Beard & McLain, Chapter 4 propeller model, Table E.1: S_prop = 0.0314 m^2,
       C_prop = 1, k_motor = 20 m/s).  Computed in SI and converted to lbf,
       JSBSim's internal force unit. -->
  <external_reactions>
    <property>fcs/throttle-pos-norm</property>
    <force name="thrust" frame="BODY">
      <function>
        <description>T = 1/2 rho S_prop C_prop ((k_motor dt)^2 - Va^2), lbf</description>
        <product>
          <value> 0.2248089431 </value>          <!-- N to lbf -->
          <value> 0.5 </value>
          <property>atmosphere/rho-slugs_ft3</property>
          <value> 515.3788184 </value>           <!-- slug/ft3 to kg/m3 -->
          <value> 0.0314 </value>                <!-- S_prop, m^2 -->
          <value> 1.0 </value>                   <!-- C_prop -->
          <difference>
            <pow>
              <product>
                <value> 20.0 </value>            <!-- k_motor, m/s -->
                <property>fcs/throttle-pos-norm</property>
              </product>
              <value> 2 </value>
            </pow>
            <pow>
              <product>
                <property>velocities/vt-fps</property>
                <value> 0.3048 </value>
              </product>
              <value> 2 </value>
            </pow>
          </difference>
        </product>
      </function>
      <location unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
      <direction> <x> 1 </x> <y> 0 </y> <z> 0 </z> </direction>
    </force>
  </external_reactions>

  <flight_control name="zagi_fcs">
    <property value="0">fcs/throttle-cmd-norm</property>

    <channel name="Pitch">
      <summer name="fcs/pitch-trim-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/elevator-control">
        <input>fcs/pitch-trim-sum</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>

    <channel name="Roll">
      <summer name="fcs/roll-trim-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto> <min> -1 </min> <max> 1 </max> </clipto>
      </summer>
      <aerosurface_scale name="fcs/aileron-control">
        <input>fcs/roll-trim-sum</input>
        <range> <min> -0.35 </min> <max> 0.35 </max> </range>
        <output>fcs/aileron-pos-rad</output>
      </aerosurface_scale>
    </channel>

    <channel name="Throttle">
      <pure_gain name="fcs/throttle-control">
        <input>fcs/throttle-cmd-norm</input>
        <gain> 1.0 </gain>
        <clipto> <min> 0 </min> <max> 1 </max> </clipto>
        <output>fcs/throttle-pos-norm</output>
      </pure_gain>
    </channel>
  </flight_control>

  <aerodynamics>

    <!-- Stall blending function sigma(alpha) (Beard & McLain, Chapter 4); M = 50, alpha0 = 0.4712 rad -->
    <function name="aero/zagi/sigma">
      <description>Beard and McLain stall blending function</description>
      <quotient>
        <sum>
          <value> 1 </value>
          <exp> <product> <value> -50 </value>
                <difference> <property>aero/alpha-rad</property> <value> 0.4712 </value> </difference>
          </product> </exp>
          <exp> <product> <value> 50 </value>
                <sum> <property>aero/alpha-rad</property> <value> 0.4712 </value> </sum>
          </product> </exp>
        </sum>
        <product>
          <sum>
            <value> 1 </value>
            <exp> <product> <value> -50 </value>
                  <difference> <property>aero/alpha-rad</property> <value> 0.4712 </value> </difference>
            </product> </exp>
          </sum>
          <sum>
            <value> 1 </value>
            <exp> <product> <value> 50 </value>
                  <sum> <property>aero/alpha-rad</property> <value> 0.4712 </value> </sum>
            </product> </exp>
          </sum>
        </product>
      </quotient>
    </function>

    <!-- Linear part of the lift curve, CL0 + CLalpha alpha -->
    <function name="aero/zagi/CL-lin">
      <sum>
        <value> 0.09167 </value>
        <product> <value> 3.5016 </value> <property>aero/alpha-rad</property> </product>
      </sum>
    </function>

    <!-- CL(alpha) with stall blend -->
    <function name="aero/zagi/CL-alpha">
      <sum>
        <product>
          <difference> <value> 1 </value> <property>aero/zagi/sigma</property> </difference>
          <property>aero/zagi/CL-lin</property>
        </product>
        <product>
          <property>aero/zagi/sigma</property>
          <value> 2 </value>
          <sign> <property>aero/alpha-rad</property> </sign>
          <pow> <sin> <property>aero/alpha-rad</property> </sin> <value> 2 </value> </pow>
          <cos> <property>aero/alpha-rad</property> </cos>
        </product>
      </sum>
    </function>

    <!-- CD(alpha) = CDp + (CL0 + CLalpha alpha)^2 / (pi e AR);
         e = 0.9, AR = b^2/S = 1.4224^2/0.2589 = 7.81464 -> pi e AR = 22.09545 -->
    <function name="aero/zagi/CD-alpha">
      <sum>
        <value> 0.0254 </value>
        <quotient>
          <pow> <property>aero/zagi/CL-lin</property> <value> 2 </value> </pow>
          <value> 22.09545 </value>
        </quotient>
      </sum>
    </function>

    <axis name="LIFT">
      <function name="aero/force/lift">
        <description>L = qbar S (CL(alpha) + CLq c/2V q + CLde de)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <property>aero/zagi/CL-alpha</property>
            <product> <value> 2.8932 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value> 0.2724 </value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/drag">
        <description>D = qbar S (CD(alpha) + CDq c/2V q + CDde de), CDq = 0</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <property>aero/zagi/CD-alpha</property>
            <product> <value> 0.0 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value> 0.3045 </value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side">
        <description>Y = qbar S (CYb beta + CYp b/2V p + CYr b/2V r + CYda da); CY0 = CYp = CYr = CYda = 0</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <product> <value> -0.07359 </value> <property>aero/beta-rad</property> </product>
            <product> <value> 0.0 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.0 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.0 </value> <property>fcs/aileron-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll">
        <description>l = qbar S b (Clb beta + Clp b/2V p + Clr b/2V r + Clda da); Cl0 = 0</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> -0.02854 </value> <property>aero/beta-rad</property> </product>
            <product> <value> -0.3209 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> 0.03066 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> 0.1682 </value> <property>fcs/aileron-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch">
        <description>m = qbar S c (Cm0 + Cma alpha + Cmq c/2V q + Cmde de)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value> -0.02338 </value>
            <product> <value> -0.5675 </value> <property>aero/alpha-rad</property> </product>
            <product> <value> -1.3990 </value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value> -0.3254 </value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw">
        <description>n = qbar S b (Cnb beta + Cnp b/2V p + Cnr b/2V r + Cnda da); Cn0 = 0.
                     Cn_beta: published 0.00040, raised to 0.005 (see header).</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value> 0.005 </value> <property>aero/beta-rad</property> </product>  <!-- published 0.00040 -->
            <product> <value> -0.01297 </value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value> -0.00434 </value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value> -0.00328 </value> <property>fcs/aileron-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>

  </aerodynamics>

</fdm_config>
