<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="harpoon_controller" guid="{137a4a66-25ed-28dc-30d9-be8d9923a770}" description="Harpoon discrete geometric attitude controller: reference governor, momentum-exchange allocation to the appendage and landing-gear trigger, sampled at h (default 5 ms)." version="0.1.0" generationTool="harpoon-fmi2 0.1.0" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="harpoon_controller" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>
  <UnitDefinitions>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/></Unit>
    <Unit name="rad/s2"><BaseUnit s="-2" rad="1"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
    <Unit name="1/s2"><BaseUnit s="-2"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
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
    <ScalarVariable name="R_11" valueReference="0" description="Measured body attitude R_b (body to world), row 1 column 1" causality="input" variability="continuous">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="R_12" valueReference="1" description="Measured attitude, row 1 column 2" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="R_13" valueReference="2" description="Measured attitude, row 1 column 3" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="R_21" valueReference="3" description="Measured attitude, row 2 column 1" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="R_22" valueReference="4" description="Measured attitude, row 2 column 2" causality="input" variability="continuous">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="R_23" valueReference="5" description="Measured attitude, row 2 column 3" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="R_31" valueReference="6" description="Measured attitude, row 3 column 1" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="R_32" valueReference="7" description="Measured attitude, row 3 column 2" causality="input" variability="continuous">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="R_33" valueReference="8" description="Measured attitude, row 3 column 3" causality="input" variability="continuous">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="omega_b_x" valueReference="9" description="Measured body rate, body x (read only with use_rate_input)" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="omega_b_y" valueReference="10" description="Measured body rate, body y" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="omega_b_z" valueReference="11" description="Measured body rate, body z" causality="input" variability="continuous">
      <Real unit="rad/s" start="0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="arm" valueReference="12" description="Operator&apos;s arm switch: the gear never fires without it" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="omega_cmd_x" valueReference="100" description="Joint-rate command, body x (held until the next sample)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="omega_cmd_y" valueReference="101" description="Joint-rate command, body y" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="omega_cmd_z" valueReference="102" description="Joint-rate command, body z" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="fire" valueReference="103" description="Fire latch for the landing gear" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="u_x" valueReference="104" description="Angular-acceleration demand u, body x" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="u_y" valueReference="105" description="Angular-acceleration demand u, body y" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="u_z" valueReference="106" description="Angular-acceleration demand u, body z" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s2"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="theta_err" valueReference="107" description="Eigen-axis angle between R_d and the attitude when the command applies (the measured one, predicted over the loop delay)" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="alpha" valueReference="108" description="Reference-governor step in [0, 1]" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="ref_q_w" valueReference="109" description="Governed reference Gamma as a quaternion, scalar part" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="ref_q_x" valueReference="110" description="Governed reference Gamma, x" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="ref_q_y" valueReference="111" description="Governed reference Gamma, y" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="ref_q_z" valueReference="112" description="Governed reference Gamma, z" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="fault" valueReference="113" description="The measurement was refused at this sample (command held)" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="omega_m_x" valueReference="114" description="Body rate used by the control law (from distinct attitudes over their true interval, predicted over the loop delay), body x" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="omega_m_y" valueReference="115" description="Body rate used, body y" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="omega_m_z" valueReference="116" description="Body rate used, body z" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="theta_est" valueReference="117" description="Dead-reckoned joint angle" causality="output" variability="discrete" initial="calculated">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="rho_used" valueReference="118" description="Allocation ratio used (body rate per joint rate)" causality="output" variability="discrete" initial="calculated">
      <Real/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="loop_delay_used" valueReference="119" description="Loop delay the command was computed for: 0 (read after its attitude was set, or Gauss-Seidel found), h (Jacobi)" causality="output" variability="discrete" initial="calculated">
      <Real unit="s"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="loop_delay_known" valueReference="120" description="The loop delay is known (feedthrough, set by loop_delay, or identified); until then the constraints hold for 0 and h" causality="output" variability="discrete" initial="calculated">
      <Boolean/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="h" valueReference="200" description="Sampling interval (use it as the communication step)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.005"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="roll_d" valueReference="201" description="Desired roll (ZYX)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="pitch_d" valueReference="202" description="Desired pitch (ZYX); pi is the perching flip" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="3.141592653589793"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="yaw_d" valueReference="203" description="Desired yaw (ZYX)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="K_R_x" valueReference="204" description="Attitude gain K2, x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/s2" start="600"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="K_R_y" valueReference="205" description="Attitude gain K2, y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/s2" start="600"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="K_R_z" valueReference="206" description="Attitude gain K2, z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/s2" start="600"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="K_omega" valueReference="207" description="Rate gain" causality="parameter" variability="fixed" initial="exact">
      <Real unit="1/s" start="60"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="rho" valueReference="208" description="Fixed body rate per joint rate (revolute, without rho_schedule)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.4"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="omega_max" valueReference="209" description="Joint-rate command limit" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="150"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="fire_angle" valueReference="210" description="Largest attitude error at which the gear may fire" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.05235987755982989"/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="fire_rate_max" valueReference="211" description="Largest body-rate norm at which the gear may fire" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" start="20"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="use_rate_input" valueReference="212" description="Take the body rate from omega_b_* instead of differencing attitudes" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="gov_enable" valueReference="213" description="Enable the reference governor (else Gamma = R_d, alpha = 1)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="gov_theta_max" valueReference="214" description="Governor: largest angle between Gamma and the measured attitude" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="1.2217304763960306"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="gov_rate_margin" valueReference="215" description="Governor: predicted command kept below gov_rate_margin * omega_max" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.9"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="gov_iterations" valueReference="216" description="Governor: bisection steps on alpha" causality="parameter" variability="fixed" initial="exact">
      <Integer min="1" max="60" start="12"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="gov_mv_locked" valueReference="217" description="Governor: Moser-Veselov existence with the locked inertia (else the body&apos;s)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="rho_x" valueReference="218" description="Fixed per-axis allocation ratio, x (spherical, without rho_schedule)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.3"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="rho_y" valueReference="219" description="Fixed per-axis allocation ratio, y" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.4"/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="rho_z" valueReference="220" description="Fixed per-axis allocation ratio, z" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.3"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="rho_schedule" valueReference="221" description="Schedule the allocation on the nominal model at the estimated joint state" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="rho_min" valueReference="222" description="Floor of the scheduled allocation ratios" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.1"/>
    </ScalarVariable>
    <!-- index 58 -->
    <ScalarVariable name="bob_servo_model" valueReference="223" description="Dead-reckon the joint through the nominal servo model (else integrate the command)" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- index 59 -->
    <ScalarVariable name="servo_lead" valueReference="224" description="Lead the command by the nominal servo lag" causality="parameter" variability="fixed" initial="exact">
      <Boolean start="true"/>
    </ScalarVariable>
    <!-- index 60 -->
    <ScalarVariable name="meas_orth_tol" valueReference="225" description="Measured matrices with ||M^T M - I||_F above this are refused" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.1"/>
    </ScalarVariable>
    <!-- index 61 -->
    <ScalarVariable name="model_joint_type" valueReference="226" description="Joint of the controller&apos;s nominal model: 0 locked, 1 revolute, 2 spherical" causality="parameter" variability="fixed" initial="exact">
      <Integer min="0" max="2" start="1"/>
    </ScalarVariable>
    <!-- index 62 -->
    <ScalarVariable name="model_m_body" valueReference="227" description="Nominal model: body mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0" start="0.0252"/>
    </ScalarVariable>
    <!-- index 63 -->
    <ScalarVariable name="model_m_app" valueReference="228" description="Nominal model: appendage mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" min="0" start="0.0048"/>
    </ScalarVariable>
    <!-- index 64 -->
    <ScalarVariable name="model_J_body_xx" valueReference="229" description="Nominal model: body principal inertia, x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="7.662899999999999e-6"/>
    </ScalarVariable>
    <!-- index 65 -->
    <ScalarVariable name="model_J_body_yy" valueReference="230" description="Nominal model: body principal inertia, y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="9.45e-6"/>
    </ScalarVariable>
    <!-- index 66 -->
    <ScalarVariable name="model_J_body_zz" valueReference="231" description="Nominal model: body principal inertia, z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.9929e-6"/>
    </ScalarVariable>
    <!-- index 67 -->
    <ScalarVariable name="model_J_app_xx" valueReference="232" description="Nominal model: appendage principal inertia, x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    </ScalarVariable>
    <!-- index 68 -->
    <ScalarVariable name="model_J_app_yy" valueReference="233" description="Nominal model: appendage principal inertia, y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    </ScalarVariable>
    <!-- index 69 -->
    <ScalarVariable name="model_J_app_zz" valueReference="234" description="Nominal model: appendage principal inertia, z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" min="0" start="1.324492947954526e-7"/>
    </ScalarVariable>
    <!-- index 70 -->
    <ScalarVariable name="model_d_body_x" valueReference="235" description="Nominal model: body COM to joint, body x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 71 -->
    <ScalarVariable name="model_d_body_y" valueReference="236" description="Nominal model: body COM to joint, body y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 72 -->
    <ScalarVariable name="model_d_body_z" valueReference="237" description="Nominal model: body COM to joint, body z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.04"/>
    </ScalarVariable>
    <!-- index 73 -->
    <ScalarVariable name="model_d_app_x" valueReference="238" description="Nominal model: appendage COM to joint, appendage x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 74 -->
    <ScalarVariable name="model_d_app_y" valueReference="239" description="Nominal model: appendage COM to joint, appendage y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0"/>
    </ScalarVariable>
    <!-- index 75 -->
    <ScalarVariable name="model_d_app_z" valueReference="240" description="Nominal model: appendage COM to joint, appendage z" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.04"/>
    </ScalarVariable>
    <!-- index 76 -->
    <ScalarVariable name="model_axis_x" valueReference="241" description="Nominal model: revolute axis, body x (normalised on use)" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 77 -->
    <ScalarVariable name="model_axis_y" valueReference="242" description="Nominal model: revolute axis, body y" causality="parameter" variability="fixed" initial="exact">
      <Real start="1"/>
    </ScalarVariable>
    <!-- index 78 -->
    <ScalarVariable name="model_axis_z" valueReference="243" description="Nominal model: revolute axis, body z" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <!-- index 79 -->
    <ScalarVariable name="model_servo_kv" valueReference="244" description="Nominal model: rate-servo gain k_v" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" min="0" start="0.0002"/>
    </ScalarVariable>
    <!-- index 80 -->
    <ScalarVariable name="model_servo_tau_max" valueReference="245" description="Nominal model: servo torque limit" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m" min="0" start="0.005"/>
    </ScalarVariable>
    <!-- index 81 -->
    <ScalarVariable name="model_servo_rate_max" valueReference="246" description="Nominal model: servo command limit" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad/s" min="0" start="150"/>
    </ScalarVariable>
    <!-- index 82 -->
    <ScalarVariable name="model_theta0" valueReference="247" description="Nominal model: joint angle at release (start of the joint estimate)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0"/>
    </ScalarVariable>
    <!-- index 83 -->
    <ScalarVariable name="loop_delay" valueReference="248" description="Samples from an attitude sample until the plant applies its command; -1 (default): 0 when the master sets the attitude before it reads the command, else found from the measurements (0 Gauss-Seidel, 1 Jacobi)" causality="parameter" variability="fixed" initial="exact">
      <Integer min="-1" max="4" start="-1"/>
    </ScalarVariable>
    <!-- index 84 -->
    <ScalarVariable name="command_delay" valueReference="249" description="Robot latency after the master reads a command (link, firmware), 0 to 4 h: predicted over on top of the loop delay; the fit&apos;s delay_ms" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" min="0" start="0"/>
    </ScalarVariable>
    <!-- index 85 -->
    <ScalarVariable name="rate_gain" valueReference="250" description="Body-rate observer gain in (0, 1]: the differenced rate corrects the model-advanced estimate by this share; 1 takes the differenced rate as it is" causality="parameter" variability="fixed" initial="exact">
      <Real min="0" max="1" start="1"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="14" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="15" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="16" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="17" dependencies="1 2 3 4 5 6 7 8 9 10 11 12 13"/>
      <Unknown index="18" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="19" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="20" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="21" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="22" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="23" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="24" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="25" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="26" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="27" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="28" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="29" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="30" dependencies="1 2 3 4 5 6 7 8 9 10 11 12"/>
      <Unknown index="31" dependencies=""/>
      <Unknown index="32" dependencies=""/>
      <Unknown index="33" dependencies=""/>
      <Unknown index="34" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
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
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
