<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="harpoon_plant" instantiationToken="{d7024271-534b-cfbc-7260-d2f06ff9f2a7}" description="Harpoon 30 g self-flipping robot: body and appendage integrated by a Lie group variational integrator, with rate servo, free-fall COM and landing gear (harpoon-v2 defaults)." version="0.1.0" generationTool="harpoon-fmi 0.1.0" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="harpoon_plant" needsExecutionTool="false" canBeInstantiatedOnlyOncePerProcess="false" canGetAndSetFMUState="true" canSerializeFMUState="true" providesDirectionalDerivatives="false" providesAdjointDerivatives="false" providesPerElementDependencies="false" canHandleVariableCommunicationStepSize="true" maxOutputDerivativeOrder="0" providesIntermediateUpdate="false" mightReturnEarlyFromDoStep="false" canReturnEarlyAfterIntermediateUpdate="false" hasEventMode="false" providesEvaluateDiscreteStates="false"/>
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
    <Category name="logStatusWarning" description="Calls returning fmi3Warning."/>
    <Category name="logStatusDiscard" description="Calls returning fmi3Discard (always logged)."/>
    <Category name="logStatusError" description="Calls returning fmi3Error (always logged)."/>
    <Category name="logStatusFatal" description="Calls returning fmi3Fatal (always logged)."/>
    <Category name="logAll" description="Every FMI function call with its arguments."/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="0.6" stepSize="0.005"/>
  <ModelVariables>
    <Float64 name="time" valueReference="999999" description="Simulation time" causality="independent" variability="continuous" unit="s"/>
    <Float64 name="omega_cmd_x" valueReference="0" description="Joint-rate command, body x (spherical joint)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="omega_cmd_y" valueReference="1" description="Joint-rate command, body y (the revolute axis)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Float64 name="omega_cmd_z" valueReference="2" description="Joint-rate command, body z (spherical joint)" causality="input" variability="continuous" unit="rad/s" start="0"/>
    <Boolean name="fire" valueReference="3" description="Fire the landing gear (latched: it fires once, at the start of the next step)" causality="input" variability="discrete" start="false"/>
    <Float64 name="q_w" valueReference="100" description="Body attitude quaternion, scalar part (Hamilton)" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="q_x" valueReference="101" description="Body attitude quaternion, x" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="q_y" valueReference="102" description="Body attitude quaternion, y" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="q_z" valueReference="103" description="Body attitude quaternion, z" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_11" valueReference="104" description="Body attitude R_b (body to world), row 1 column 1" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_12" valueReference="105" description="Body attitude R_b, row 1 column 2" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_13" valueReference="106" description="Body attitude R_b, row 1 column 3" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_21" valueReference="107" description="Body attitude R_b, row 2 column 1" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_22" valueReference="108" description="Body attitude R_b, row 2 column 2" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_23" valueReference="109" description="Body attitude R_b, row 2 column 3" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_31" valueReference="110" description="Body attitude R_b, row 3 column 1" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_32" valueReference="111" description="Body attitude R_b, row 3 column 2" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="R_33" valueReference="112" description="Body attitude R_b, row 3 column 3" causality="output" variability="continuous" initial="calculated"/>
    <Float64 name="roll" valueReference="113" description="ZYX roll" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="pitch" valueReference="114" description="ZYX pitch (within +-pi/2)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="yaw" valueReference="115" description="ZYX yaw" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="pitch_planar" valueReference="116" description="Longitudinal angle atan2(R13, R33), full +-pi" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="omega_b_x" valueReference="117" description="Body rate, body x (gyro)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="omega_b_y" valueReference="118" description="Body rate, body y (gyro)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="omega_b_z" valueReference="119" description="Body rate, body z (gyro)" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="theta" valueReference="120" description="Joint angle (revolute and locked; 0 for spherical)" causality="output" variability="continuous" initial="calculated" unit="rad"/>
    <Float64 name="theta_dot" valueReference="121" description="Joint rate about the axis" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="omega_rel_x" valueReference="122" description="Appendage rate relative to the body, body x" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="omega_rel_y" valueReference="123" description="Appendage rate relative to the body, body y" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="omega_rel_z" valueReference="124" description="Appendage rate relative to the body, body z" causality="output" variability="continuous" initial="calculated" unit="rad/s"/>
    <Float64 name="p_x" valueReference="125" description="Body COM position, world x" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="p_y" valueReference="126" description="Body COM position, world y" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="p_z" valueReference="127" description="Body COM position, world z (up)" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="v_x" valueReference="128" description="Body COM velocity, world x" causality="output" variability="continuous" initial="calculated" unit="m/s"/>
    <Float64 name="v_y" valueReference="129" description="Body COM velocity, world y" causality="output" variability="continuous" initial="calculated" unit="m/s"/>
    <Float64 name="v_z" valueReference="130" description="Body COM velocity, world z" causality="output" variability="continuous" initial="calculated" unit="m/s"/>
    <Float64 name="L_x" valueReference="131" description="Total angular momentum about the system COM, world x" causality="output" variability="continuous" initial="calculated" unit="kg.m2/s"/>
    <Float64 name="L_y" valueReference="132" description="Total angular momentum about the system COM, world y" causality="output" variability="continuous" initial="calculated" unit="kg.m2/s"/>
    <Float64 name="L_z" valueReference="133" description="Total angular momentum about the system COM, world z" causality="output" variability="continuous" initial="calculated" unit="kg.m2/s"/>
    <Float64 name="energy" valueReference="134" description="Attitude kinetic energy" causality="output" variability="continuous" initial="calculated" unit="J"/>
    <Float64 name="tau_x" valueReference="135" description="Applied motor torque, body x" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Float64 name="tau_y" valueReference="136" description="Applied motor torque, body y" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Float64 name="tau_z" valueReference="137" description="Applied motor torque, body z" causality="output" variability="continuous" initial="calculated" unit="N.m"/>
    <Boolean name="gear_fired" valueReference="138" description="The landing gear has been fired" causality="output" variability="discrete" initial="calculated"/>
    <Boolean name="gear_hit" valueReference="139" description="The landing gear has reached the ceiling" causality="output" variability="discrete" initial="calculated"/>
    <Float64 name="gear_p_x" valueReference="140" description="Gear position, world x (the body COM until fired)" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="gear_p_y" valueReference="141" description="Gear position, world y" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="gear_p_z" valueReference="142" description="Gear position, world z" causality="output" variability="continuous" initial="calculated" unit="m"/>
    <Float64 name="gear_hit_angle" valueReference="143" description="Angle between the gear axis and +Z at firing (0 until fired)" causality="output" variability="discrete" initial="calculated" unit="rad"/>
    <Float64 name="t_hit" valueReference="144" description="Time the gear hit the ceiling (0 until it has)" causality="output" variability="discrete" initial="calculated" unit="s"/>
    <Float64 name="cmd_applied_x" valueReference="145" description="Joint-rate command held over the last step (the input at its fmi2DoStep; 0 before the first), body x" causality="output" variability="discrete" initial="calculated" unit="rad/s"/>
    <Float64 name="cmd_applied_y" valueReference="146" description="Joint-rate command held over the last step, body y" causality="output" variability="discrete" initial="calculated" unit="rad/s"/>
    <Float64 name="cmd_applied_z" valueReference="147" description="Joint-rate command held over the last step, body z" causality="output" variability="discrete" initial="calculated" unit="rad/s"/>
    <Float64 name="t_fired" valueReference="148" description="Time the gear was fired: the start of the step whose fire input was true (0 until fired)" causality="output" variability="discrete" initial="calculated" unit="s"/>
    <Int32 name="joint_type" valueReference="200" description="Joint: 0 locked, 1 revolute (Harpoon), 2 spherical" causality="parameter" variability="fixed" initial="exact" min="0" max="2" start="1"/>
    <Float64 name="m_body" valueReference="201" description="Body mass" causality="parameter" variability="fixed" initial="exact" unit="kg" min="0" start="0.0252"/>
    <Float64 name="m_app" valueReference="202" description="Appendage mass" causality="parameter" variability="fixed" initial="exact" unit="kg" min="0" start="0.0048"/>
    <Float64 name="J_body_xx" valueReference="203" description="Body principal inertia about its COM, body x" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="7.662899999999999e-6"/>
    <Float64 name="J_body_yy" valueReference="204" description="Body principal inertia, body y" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="9.45e-6"/>
    <Float64 name="J_body_zz" valueReference="205" description="Body principal inertia, body z" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="1.9929e-6"/>
    <Float64 name="J_app_xx" valueReference="206" description="Appendage principal inertia about its COM, appendage x" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    <Float64 name="J_app_yy" valueReference="207" description="Appendage principal inertia, appendage y" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    <Float64 name="J_app_zz" valueReference="208" description="Appendage principal inertia, appendage z" causality="parameter" variability="fixed" initial="exact" unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    <Float64 name="d_body_x" valueReference="209" description="Body COM to joint, body x" causality="parameter" variability="fixed" initial="exact" unit="m" start="0"/>
    <Float64 name="d_body_y" valueReference="210" description="Body COM to joint, body y" causality="parameter" variability="fixed" initial="exact" unit="m" start="0"/>
    <Float64 name="d_body_z" valueReference="211" description="Body COM to joint, body z" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.04"/>
    <Float64 name="d_app_x" valueReference="212" description="Appendage COM to joint, appendage x" causality="parameter" variability="fixed" initial="exact" unit="m" start="0"/>
    <Float64 name="d_app_y" valueReference="213" description="Appendage COM to joint, appendage y" causality="parameter" variability="fixed" initial="exact" unit="m" start="0"/>
    <Float64 name="d_app_z" valueReference="214" description="Appendage COM to joint, appendage z" causality="parameter" variability="fixed" initial="exact" unit="m" start="0.04"/>
    <Float64 name="axis_x" valueReference="215" description="Revolute axis, body x (normalised on use)" causality="parameter" variability="fixed" initial="exact" start="0"/>
    <Float64 name="axis_y" valueReference="216" description="Revolute axis, body y" causality="parameter" variability="fixed" initial="exact" start="1"/>
    <Float64 name="axis_z" valueReference="217" description="Revolute axis, body z" causality="parameter" variability="fixed" initial="exact" start="0"/>
    <Float64 name="servo_kv" valueReference="218" description="Rate-servo gain k_v (0: motor off)" causality="parameter" variability="fixed" initial="exact" unit="N.m.s/rad" min="0" start="0.0002"/>
    <Float64 name="servo_tau_max" valueReference="219" description="Servo torque limit" causality="parameter" variability="fixed" initial="exact" unit="N.m" min="0" start="0.005"/>
    <Float64 name="servo_rate_max" valueReference="220" description="Servo command limit" causality="parameter" variability="fixed" initial="exact" unit="rad/s" min="0" start="150"/>
    <Float64 name="roll0" valueReference="221" description="Release roll (ZYX)" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="pitch0" valueReference="222" description="Release pitch (ZYX)" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="yaw0" valueReference="223" description="Release yaw (ZYX)" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="omega_b0_x" valueReference="224" description="Release body rate, body x" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="omega_b0_y" valueReference="225" description="Release body rate, body y" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="omega_b0_z" valueReference="226" description="Release body rate, body z" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="theta0" valueReference="227" description="Release joint angle" causality="parameter" variability="fixed" initial="exact" unit="rad" start="0"/>
    <Float64 name="theta_dot0" valueReference="228" description="Release joint rate" causality="parameter" variability="fixed" initial="exact" unit="rad/s" start="0"/>
    <Float64 name="p0_x" valueReference="229" description="Release body COM position, world x" causality="parameter" variability="fixed" initial="exact" unit="m" start="0"/>
    <Float64 name="p0_y" valueReference="230" description="Release body COM position, world y" causality="parameter" variability="fixed" initial="exact" unit="m" start="0"/>
    <Float64 name="p0_z" valueReference="231" description="Release body COM position, world z" causality="parameter" variability="fixed" initial="exact" unit="m" start="1.6"/>
    <Float64 name="v0_x" valueReference="232" description="Release body COM velocity, world x" causality="parameter" variability="fixed" initial="exact" unit="m/s" start="0"/>
    <Float64 name="v0_y" valueReference="233" description="Release body COM velocity, world y" causality="parameter" variability="fixed" initial="exact" unit="m/s" start="0"/>
    <Float64 name="v0_z" valueReference="234" description="Release body COM velocity, world z" causality="parameter" variability="fixed" initial="exact" unit="m/s" start="0"/>
    <Float64 name="h_max" valueReference="235" description="Largest internal LGVI step" causality="parameter" variability="fixed" initial="exact" unit="s" start="0.001"/>
    <Int32 name="mv_solver" valueReference="236" description="Moser-Veselov solver: 1 Newton-Rodrigues, 2 Hamiltonian/Schur" causality="parameter" variability="fixed" initial="exact" min="1" max="2" start="1"/>
    <Float64 name="ceiling_height" valueReference="237" description="Ceiling height, world z" causality="parameter" variability="fixed" initial="exact" unit="m" start="2"/>
    <Float64 name="gear_speed" valueReference="238" description="Gear launch speed relative to the body, along body -z" causality="parameter" variability="fixed" initial="exact" unit="m/s" start="10"/>
    <Float64 name="gravity" valueReference="239" description="Gravitational acceleration along -Z" causality="parameter" variability="fixed" initial="exact" unit="m/s2" start="9.81"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="100" dependencies=""/>
    <Output valueReference="101" dependencies=""/>
    <Output valueReference="102" dependencies=""/>
    <Output valueReference="103" dependencies=""/>
    <Output valueReference="104" dependencies=""/>
    <Output valueReference="105" dependencies=""/>
    <Output valueReference="106" dependencies=""/>
    <Output valueReference="107" dependencies=""/>
    <Output valueReference="108" dependencies=""/>
    <Output valueReference="109" dependencies=""/>
    <Output valueReference="110" dependencies=""/>
    <Output valueReference="111" dependencies=""/>
    <Output valueReference="112" dependencies=""/>
    <Output valueReference="113" dependencies=""/>
    <Output valueReference="114" dependencies=""/>
    <Output valueReference="115" dependencies=""/>
    <Output valueReference="116" dependencies=""/>
    <Output valueReference="117" dependencies=""/>
    <Output valueReference="118" dependencies=""/>
    <Output valueReference="119" dependencies=""/>
    <Output valueReference="120" dependencies=""/>
    <Output valueReference="121" dependencies=""/>
    <Output valueReference="122" dependencies=""/>
    <Output valueReference="123" dependencies=""/>
    <Output valueReference="124" dependencies=""/>
    <Output valueReference="125" dependencies=""/>
    <Output valueReference="126" dependencies=""/>
    <Output valueReference="127" dependencies=""/>
    <Output valueReference="128" dependencies=""/>
    <Output valueReference="129" dependencies=""/>
    <Output valueReference="130" dependencies=""/>
    <Output valueReference="131" dependencies=""/>
    <Output valueReference="132" dependencies=""/>
    <Output valueReference="133" dependencies=""/>
    <Output valueReference="134" dependencies=""/>
    <Output valueReference="135" dependencies=""/>
    <Output valueReference="136" dependencies=""/>
    <Output valueReference="137" dependencies=""/>
    <Output valueReference="138" dependencies=""/>
    <Output valueReference="139" dependencies=""/>
    <Output valueReference="140" dependencies=""/>
    <Output valueReference="141" dependencies=""/>
    <Output valueReference="142" dependencies=""/>
    <Output valueReference="143" dependencies=""/>
    <Output valueReference="144" dependencies=""/>
    <Output valueReference="145" dependencies=""/>
    <Output valueReference="146" dependencies=""/>
    <Output valueReference="147" dependencies=""/>
    <Output valueReference="148" dependencies=""/>
    <InitialUnknown valueReference="100"/>
    <InitialUnknown valueReference="101"/>
    <InitialUnknown valueReference="102"/>
    <InitialUnknown valueReference="103"/>
    <InitialUnknown valueReference="104"/>
    <InitialUnknown valueReference="105"/>
    <InitialUnknown valueReference="106"/>
    <InitialUnknown valueReference="107"/>
    <InitialUnknown valueReference="108"/>
    <InitialUnknown valueReference="109"/>
    <InitialUnknown valueReference="110"/>
    <InitialUnknown valueReference="111"/>
    <InitialUnknown valueReference="112"/>
    <InitialUnknown valueReference="113"/>
    <InitialUnknown valueReference="114"/>
    <InitialUnknown valueReference="115"/>
    <InitialUnknown valueReference="116"/>
    <InitialUnknown valueReference="117"/>
    <InitialUnknown valueReference="118"/>
    <InitialUnknown valueReference="119"/>
    <InitialUnknown valueReference="120"/>
    <InitialUnknown valueReference="121"/>
    <InitialUnknown valueReference="122"/>
    <InitialUnknown valueReference="123"/>
    <InitialUnknown valueReference="124"/>
    <InitialUnknown valueReference="125"/>
    <InitialUnknown valueReference="126"/>
    <InitialUnknown valueReference="127"/>
    <InitialUnknown valueReference="128"/>
    <InitialUnknown valueReference="129"/>
    <InitialUnknown valueReference="130"/>
    <InitialUnknown valueReference="131"/>
    <InitialUnknown valueReference="132"/>
    <InitialUnknown valueReference="133"/>
    <InitialUnknown valueReference="134"/>
    <InitialUnknown valueReference="135"/>
    <InitialUnknown valueReference="136"/>
    <InitialUnknown valueReference="137"/>
    <InitialUnknown valueReference="138"/>
    <InitialUnknown valueReference="139"/>
    <InitialUnknown valueReference="140"/>
    <InitialUnknown valueReference="141"/>
    <InitialUnknown valueReference="142"/>
    <InitialUnknown valueReference="143"/>
    <InitialUnknown valueReference="144"/>
    <InitialUnknown valueReference="145"/>
    <InitialUnknown valueReference="146"/>
    <InitialUnknown valueReference="147"/>
    <InitialUnknown valueReference="148"/>
  </ModelStructure>
</fmiModelDescription>
