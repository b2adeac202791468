# case: yaml_deep_block
# expect-field: a0.a1.a2.a3.a4.a5.a6.a7.a8.a9.a10.a11.a12.a13.a14.a15.a16.a17.a18.a19.a20.a21.a22.a23.a24.a25.a26.a27.a28.a29.a30.a31.a32
# expect-line: 50
# expect-message: nested too deeply
# commands: all
#
cdyn: 1
coordinates: [x1, x2]
parameters:
  k: 1
forces: ["-k*x1", "-x2"]
constraints:
  holonomic: ["x1 - x2**2/2"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.1}
a0:
  a1:
    a2:
      a3:
        a4:
          a5:
            a6:
              a7:
                a8:
                  a9:
                    a10:
                      a11:
                        a12:
                          a13:
                            a14:
                              a15:
                                a16:
                                  a17:
                                    a18:
                                      a19:
                                        a20:
                                          a21:
                                            a22:
                                              a23:
                                                a24:
                                                  a25:
                                                    a26:
                                                      a27:
                                                        a28:
                                                          a29:
                                                            a30:
                                                              a31:
                                                                a32:
                                                                  a33:
                                                                    a34:
                                                                      a35:
                                                                        a36:
                                                                          a37:
                                                                            a38:
                                                                              a39:
                                                                                x: 1
simulate:
  t_end: 0.5
