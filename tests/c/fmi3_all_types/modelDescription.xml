<?xml version="1.0" encoding="UTF-8"?>
<!-- The bench's FMI 3.0 test FMU: a variable of every type, arrays, FMU states and a Discard
     mode. Its dynamics are in all_types.c (one comment per output). -->
<fmiModelDescription
  fmiVersion="3.0"
  modelName="AllTypes"
  description="FMI 3.0 Co-Simulation test FMU with a variable of every type"
  generationTool="hand-written (harpoon-bench tests)"
  instantiationToken="{a6e1f3c0-3b7d-4e0a-9d51-fmi3alltypes}"
  variableNamingConvention="flat">

  <CoSimulation
    modelIdentifier="fmi3_all_types"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUState="true"
    canSerializeFMUState="true"
    hasEventMode="false"
    canReturnEarlyAfterIntermediateUpdate="false"
    fixedInternalStepSize="0.001"/>

  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/><DisplayUnit name="km/h" factor="3.6"/></Unit>
  </UnitDefinitions>

  <TypeDefinitions>
    <Float64Type name="Position" quantity="Length" unit="m"/>
    <EnumerationType name="Mode">
      <Item name="off" value="1"/>
      <Item name="slow" value="2"/>
      <Item name="fast" value="3"/>
    </EnumerationType>
  </TypeDefinitions>

  <LogCategories>
    <Category name="logEvents"/>
    <Category name="logStatusError"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>

  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2" unit="m/s"/>
    <Float64 name="discard_at" valueReference="2" causality="parameter" variability="fixed" start="-1"
      description="a time at which fmi3DoStep stops with fmi3Discard (negative: never)"/>
    <Float64 name="max_step" valueReference="5" causality="parameter" variability="fixed" start="1e300"
      description="steps longer than this are discarded (fmi3Discard, not terminated: a master may retry shorter ones)"/>
    <String name="label" valueReference="3" causality="parameter" variability="fixed">
      <Start value="abc"/>
    </String>
    <Int16 name="offsets" valueReference="4" causality="parameter" variability="fixed" start="1 -2 3">
      <Dimension start="3"/>
    </Int16>

    <Float64 name="u_f64" valueReference="10" causality="input" start="0.5" unit="m/s"/>
    <Float32 name="u_f32" valueReference="11" causality="input" start="0.25"/>
    <Int8 name="u_i8" valueReference="12" causality="input" start="-100"/>
    <UInt8 name="u_u8" valueReference="13" causality="input" start="250"/>
    <Int16 name="u_i16" valueReference="14" causality="input" start="-32000"/>
    <UInt16 name="u_u16" valueReference="15" causality="input" start="65530"/>
    <Int32 name="u_i32" valueReference="16" causality="input" start="-2147483600"/>
    <UInt32 name="u_u32" valueReference="17" causality="input" start="4294967200"/>
    <Int64 name="u_i64" valueReference="18" causality="input" start="-9223372036854775800"/>
    <UInt64 name="u_u64" valueReference="19" causality="input" start="18446744073709551500"/>
    <Boolean name="u_bool" valueReference="20" causality="input" start="true"/>
    <String name="u_str" valueReference="21" causality="input">
      <Start value="in"/>
    </String>
    <Binary name="u_bin" valueReference="22" causality="input" maxSize="32">
      <Start value="0a0b0c"/>
    </Binary>
    <Float64 name="u_vec" valueReference="23" causality="input" start="1 2 3">
      <Dimension start="3"/>
    </Float64>
    <Enumeration name="u_mode" valueReference="24" causality="input" declaredType="Mode" start="2"/>

    <Float64 name="x" valueReference="30" causality="output" declaredType="Position"
      description="integral of k u_f64 + 1"/>
    <Float32 name="y_f32" valueReference="31" causality="output"/>
    <Int8 name="y_i8" valueReference="32" causality="output"/>
    <UInt8 name="y_u8" valueReference="33" causality="output"/>
    <Int16 name="y_i16" valueReference="34" causality="output"/>
    <UInt16 name="y_u16" valueReference="35" causality="output"/>
    <Int32 name="y_i32" valueReference="36" causality="output"/>
    <UInt32 name="y_u32" valueReference="37" causality="output"/>
    <Int64 name="y_i64" valueReference="38" causality="output"/>
    <UInt64 name="y_u64" valueReference="39" causality="output"/>
    <Boolean name="y_bool" valueReference="40" causality="output"/>
    <String name="y_str" valueReference="41" causality="output"/>
    <Binary name="y_bin" valueReference="42" causality="output"/>
    <Float64 name="y_mat" valueReference="43" causality="output">
      <Dimension start="2"/>
      <Dimension start="3"/>
    </Float64>
    <Enumeration name="y_mode" valueReference="44" causality="output" declaredType="Mode"/>
    <Int32 name="steps" valueReference="45" causality="output"/>
  </ModelVariables>

  <ModelStructure>
    <Output valueReference="30" dependencies=""/>
    <Output valueReference="31" dependencies="11"/>
    <Output valueReference="32" dependencies="12"/>
    <Output valueReference="33" dependencies="13"/>
    <Output valueReference="34" dependencies="14"/>
    <Output valueReference="35" dependencies="15"/>
    <Output valueReference="36" dependencies="16"/>
    <Output valueReference="37" dependencies="17"/>
    <Output valueReference="38" dependencies="18"/>
    <Output valueReference="39" dependencies="19"/>
    <Output valueReference="40" dependencies="20"/>
    <Output valueReference="41" dependencies="21"/>
    <Output valueReference="42" dependencies="22"/>
    <Output valueReference="43" dependencies="23"/>
    <Output valueReference="44" dependencies="24"/>
    <Output valueReference="45" dependencies=""/>
  </ModelStructure>
</fmiModelDescription>
