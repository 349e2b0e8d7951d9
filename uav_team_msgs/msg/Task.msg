# One task of a plan (task library of ARCHITECTURE section 5).
string TYPE_SURVEY_AREA=survey_area
string TYPE_TRACK_TARGET=track_target
string TYPE_ORBIT_POINT=orbit_point
string TYPE_ESCORT=escort
string TYPE_GOTO=goto
string TYPE_RETURN=return
string TYPE_FORMATION=formation
string task_id
string type
string target_id                  # target / escorted vehicle id ("" if none)
geometry_msgs/Point[] area        # m, ENU polygon (survey) or waypoints (goto)
geometry_msgs/Point point         # m, ENU point of interest (orbit, goto)
float64 radius                    # m, orbit radius (0 = law decides)
float64 altitude                  # m, ENU z
float64 speed                     # m/s
float64 duration                  # s, 0 = until completed / replaced
float64 priority                  # higher first
string[] required_capabilities    # e.g. ["camera"], ["fixed_wing"]
FormationSpec formation           # formation to fly for this task (law "" = none)
geometry_msgs/Point[] route       # m, ENU route planned for this vehicle
