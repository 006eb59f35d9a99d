<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="harpoon_plant" guid="{58d7a460-5515-21be-8820-57b956f36fb5}" description="Harpoon 30 g self-flipping robot: body and appendage integrated by a Lie group variational integrator, with rate servo, free-fall COM and landing gear (harpoon-v2 defaults)." version="0.1.0" generationTool="harpoon-fmi2 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="harpoon_plant" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="kg.m2/s"><BaseUnit kg="1" m="2" s="-1"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="J"><BaseUnit kg="1" m="2" s="-2"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Model events: initialization, gear fired, state restored."/>
    <Category name="logStatusWarning" description="Calls returning fmi2Warning."/>
    <Category name="logStatusDiscard" description="Calls returning fmi2Discard (always logged)."/>
    <Category name="logStatusError" description="Calls returning fmi2Error (always logged)."/>
    <Category name="logStatusFatal" description="Calls returning fmi2Fatal (always logged)."/>
    <Category name="logStatusPending" description="Calls returning fmi2Pending (never happens: steps are synchronous)."/>
    <Category name="logAll" description="Every FMI function call with its arguments."/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.6" stepSize="0.005"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="omega_cmd_x" valueReference="0" description="Joint-rate command, body x (spherical joint)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="omega_cmd_y" valueReference="1" description="Joint-rate command, body y (the revolute axis)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="omega_cmd_z" valueReference="2" description="Joint-rate command, body z (spherical joint)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="fire" valueReference="3" description="Fire the landing gear (latched: it fires once, at the start of the next step)" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="q_w" valueReference="100" description="Body attitude quaternion, scalar part (Hamilton)" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="q_x" valueReference="101" description="Body attitude quaternion, x" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="q_y" valueReference="102" description="Body attitude quaternion, y" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="q_z" valueReference="103" description="Body attitude quaternion, z" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="R_11" valueReference="104" description="Body attitude R_b (body to world), row 1 column 1" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="R_12" valueReference="105" description="Body attitude R_b, row 1 column 2" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="R_13" valueReference="106" description="Body attitude R_b, row 1 column 3" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="R_21" valueReference="107" description="Body attitude R_b, row 2 column 1" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="R_22" valueReference="108" description="Body attitude R_b, row 2 column 2" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="R_23" valueReference="109" description="Body attitude R_b, row 2 column 3" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="R_31" valueReference="110" description="Body attitude R_b, row 3 column 1" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="R_32" valueReference="111" description="Body attitude R_b, row 3 column 2" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="R_33" valueReference="112" description="Body attitude R_b, row 3 column 3" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="roll" valueReference="113" description="ZYX roll" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="pitch" valueReference="114" description="ZYX pitch (within +-pi/2)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="yaw" valueReference="115" description="ZYX yaw" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="pitch_planar" valueReference="116" description="Longitudinal angle atan2(R13, R33), full +-pi" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="omega_b_x" valueReference="117" description="Body rate, body x (gyro)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="omega_b_y" valueReference="118" description="Body rate, body y (gyro)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="omega_b_z" valueReference="119" description="Body rate, body z (gyro)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="theta" valueReference="120" description="Joint angle (revolute and locked; 0 for spherical)" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="theta_dot" valueReference="121" description="Joint rate about the axis" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="omega_rel_x" valueReference="122" description="Appendage rate relative to the body, body x" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="omega_rel_y" valueReference="123" description="Appendage rate relative to the body, body y" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="omega_rel_z" valueReference="124" description="Appendage rate relative to the body, body z" causality="output" variability="continuous" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="p_x" valueReference="125" description="Body COM position, world x" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="p_y" valueReference="126" description="Body COM position, world y" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="p_z" valueReference="127" description="Body COM position, world z (up)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="v_x" valueReference="128" description="Body COM velocity, world x" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="v_y" valueReference="129" description="Body COM velocity, world y" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="v_z" valueReference="130" description="Body COM velocity, world z" causality="output" variability="continuous" initial="calculated">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="L_x" valueReference="131" description="Total angular momentum about the system COM, world x" causality="output" variability="continuous" initial="calculated">
      <Real unit="kg.m2/s"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="L_y" valueReference="132" description="Total angular momentum about the system COM, world y" causality="output" variability="continuous" initial="calculated">
      <Real unit="kg.m2/s"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="L_z" valueReference="133" description="Total angular momentum about the system COM, world z" causality="output" variability="continuous" initial="calculated">
      <Real unit="kg.m2/s"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="energy" valueReference="134" description="Attitude kinetic energy" causality="output" variability="continuous" initial="calculated">
      <Real unit="J"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="tau_x" valueReference="135" description="Applied motor torque, body x" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="tau_y" valueReference="136" description="Applied motor torque, body y" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="tau_z" valueReference="137" description="Applied motor torque, body z" causality="output" variability="continuous" initial="calculated">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="gear_fired" valueReference="138" description="The landing gear has been fired" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="gear_hit" valueReference="139" description="The landing gear has reached the ceiling" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="gear_p_x" valueReference="140" description="Gear position, world x (the body COM until fired)" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="gear_p_y" valueReference="141" description="Gear position, world y" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="gear_p_z" valueReference="142" description="Gear position, world z" causality="output" variability="continuous" initial="calculated">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="gear_hit_angle" valueReference="143" description="Angle between the gear axis and +Z at firing (0 until fired)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="t_hit" valueReference="144" description="Time the gear hit the ceiling (0 until it has)" causality="output" variability="discrete" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="cmd_applied_x" valueReference="145" description="Joint-rate command held over the last step (the input at its fmi2DoStep; 0 before the first), body x" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="cmd_applied_y" valueReference="146" description="Joint-rate command held over the last step, body y" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="cmd_applied_z" valueReference="147" description="Joint-rate command held over the last step, body z" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="t_fired" valueReference="148" description="Time the gear was fired: the start of the step whose fire input was true (0 until fired)" causality="output" variability="discrete" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="joint_type" valueReference="200" description="Joint: 0 locked, 1 revolute (Harpoon), 2 spherical" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2" start="1"/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="m_body" valueReference="201" description="Body mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0" start="0.0252"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="m_app" valueReference="202" description="Appendage mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0" start="0.0048"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="J_body_xx" valueReference="203" description="Body principal inertia about its COM, body x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="7.662899999999999e-6"/>
    </ScalarVariable>
    <!-- index 58 -->
    <ScalarVariable name="J_body_yy" valueReference="204" description="Body principal inertia, body y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="9.45e-6"/>
    </ScalarVariable>
    <!-- index 59 -->
    <ScalarVariable name="J_body_zz" valueReference="205" description="Body principal inertia, body z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.9929e-6"/>
    </ScalarVariable>
    <!-- index 60 -->
    <ScalarVariable name="J_app_xx" valueReference="206" description="Appendage principal inertia about its COM, appendage x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    </ScalarVariable>
    <!-- index 61 -->
    <ScalarVariable name="J_app_yy" valueReference="207" description="Appendage principal inertia, appendage y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    </ScalarVariable>
    <!-- index 62 -->
    <ScalarVariable name="J_app_zz" valueReference="208" description="Appendage principal inertia, appendage z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    </ScalarVariable>
    <!-- index 63 -->
    <ScalarVariable name="d_body_x" valueReference="209" description="Body COM to joint, body x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 64 -->
    <ScalarVariable name="d_body_y" valueReference="210" description="Body COM to joint, body y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 65 -->
    <ScalarVariable name="d_body_z" valueReference="211" description="Body COM to joint, body z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.04"/>
    </ScalarVariable>
    <!-- index 66 -->
    <ScalarVariable name="d_app_x" valueReference="212" description="Appendage COM to joint, appendage x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 67 -->
    <ScalarVariable name="d_app_y" valueReference="213" description="Appendage COM to joint, appendage y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 68 -->
    <ScalarVariable name="d_app_z" valueReference="214" description="Appendage COM to joint, appendage z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.04"/>
    </ScalarVariable>
    <!-- index 69 -->
    <ScalarVariable name="axis_x" valueReference="215" description="Revolute axis, body x (normalised on use)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 70 -->
    <ScalarVariable name="axis_y" valueReference="216" description="Revolute axis, body y" causality="parameter" variability="fixed" initial="exact">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 71 -->
    <ScalarVariable name="axis_z" valueReference="217" description="Revolute axis, body z" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 72 -->
    <ScalarVariable name="servo_kv" valueReference="218" description="Rate-servo gain k_v (0: motor off)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" min="0" start="0.0002"/>
    </ScalarVariable>
    <!-- index 73 -->
    <ScalarVariable name="servo_tau_max" valueReference="219" description="Servo torque limit" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m" min="0" start="0.005"/>
    </ScalarVariable>
    <!-- index 74 -->
    <ScalarVariable name="servo_rate_max" valueReference="220" description="Servo command limit" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" min="0" start="150"/>
    </ScalarVariable>
    <!-- index 75 -->
    <ScalarVariable name="roll0" valueReference="221" description="Release roll (ZYX)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 76 -->
    <ScalarVariable name="pitch0" valueReference="222" description="Release pitch (ZYX)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 77 -->
    <ScalarVariable name="yaw0" valueReference="223" description="Release yaw (ZYX)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 78 -->
    <ScalarVariable name="omega_b0_x" valueReference="224" description="Release body rate, body x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 79 -->
    <ScalarVariable name="omega_b0_y" valueReference="225" description="Release body rate, body y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 80 -->
    <ScalarVariable name="omega_b0_z" valueReference="226" description="Release body rate, body z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 81 -->
    <ScalarVariable name="theta0" valueReference="227" description="Release joint angle" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 82 -->
    <ScalarVariable name="theta_dot0" valueReference="228" description="Release joint rate" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 83 -->
    <ScalarVariable name="p0_x" valueReference="229" description="Release body COM position, world x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 84 -->
    <ScalarVariable name="p0_y" valueReference="230" description="Release body COM position, world y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 85 -->
    <ScalarVariable name="p0_z" valueReference="231" description="Release body COM position, world z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="1.6"/>
    </ScalarVariable>
    <!-- index 86 -->
    <ScalarVariable name="v0_x" valueReference="232" description="Release body COM velocity, world x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 87 -->
    <ScalarVariable name="v0_y" valueReference="233" description="Release body COM velocity, world y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 88 -->
    <ScalarVariable name="v0_z" valueReference="234" description="Release body COM velocity, world z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="0"/>
    </ScalarVariable>
    <!-- index 89 -->
    <ScalarVariable name="h_max" valueReference="235" description="Largest internal LGVI step" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.001"/>
    </ScalarVariable>
    <!-- index 90 -->
    <ScalarVariable name="mv_solver" valueReference="236" description="Moser-Veselov solver: 1 Newton-Rodrigues, 2 Hamiltonian/Schur" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="2" start="1"/>
    </ScalarVariable>
    <!-- index 91 -->
    <ScalarVariable name="ceiling_height" valueReference="237" description="Ceiling height, world z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="2"/>
    </ScalarVariable>
    <!-- index 92 -->
    <ScalarVariable name="gear_speed" valueReference="238" description="Gear launch speed relative to the body, along body -z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s" start="10"/>
    </ScalarVariable>
    <!-- index 93 -->
    <ScalarVariable name="gravity" valueReference="239" description="Gravitational acceleration along -Z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/s2" start="9.81"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
      <Unknown index="9" dependencies=""/>
      <Unknown index="10" dependencies=""/>
      <Unknown index="11" dependencies=""/>
      <Unknown index="12" dependencies=""/>
      <Unknown index="13" dependencies=""/>
      <Unknown index="14" dependencies=""/>
      <Unknown index="15" dependencies=""/>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies=""/>
      <Unknown index="18" dependencies=""/>
      <Unknown index="19" dependencies=""/>
      <Unknown index="20" dependencies=""/>
      <Unknown index="21" dependencies=""/>
      <Unknown index="22" dependencies=""/>
      <Unknown index="23" dependencies=""/>
      <Unknown index="24" dependencies=""/>
      <Unknown index="25" dependencies=""/>
      <Unknown index="26" dependencies=""/>
      <Unknown index="27" dependencies=""/>
      <Unknown index="28" dependencies=""/>
      <Unknown index="29" dependencies=""/>
      <Unknown index="30" dependencies=""/>
      <Unknown index="31" dependencies=""/>
      <Unknown index="32" dependencies=""/>
      <Unknown index="33" dependencies=""/>
      <Unknown index="34" dependencies=""/>
      <Unknown index="35" dependencies=""/>
      <Unknown index="36" dependencies=""/>
      <Unknown index="37" dependencies=""/>
      <Unknown index="38" dependencies=""/>
      <Unknown index="39" dependencies=""/>
      <Unknown index="40" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies=""/>
      <Unknown index="43" dependencies=""/>
      <Unknown index="44" dependencies=""/>
      <Unknown index="45" dependencies=""/>
      <Unknown index="46" dependencies=""/>
      <Unknown index="47" dependencies=""/>
      <Unknown index="48" dependencies=""/>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
      <Unknown index="51" dependencies=""/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
      <Unknown index="9"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
      <Unknown index="12"/>
      <Unknown index="13"/>
      <Unknown index="14"/>
      <Unknown index="15"/>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="30"/>
      <Unknown index="31"/>
      <Unknown index="32"/>
      <Unknown index="33"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="37"/>
      <Unknown index="38"/>
      <Unknown index="39"/>
      <Unknown index="40"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="43"/>
      <Unknown index="44"/>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
