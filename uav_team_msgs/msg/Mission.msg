# A mission submitted by the commander.
string mission_id
string description
geometry_msgs/Point[] survey_area # m, ENU polygon ("survey a district"); empty if none
TargetInfo[] targets
Zone[] zones                      # no-fly, hazard, buildings
Task[] requested_tasks            # explicit tasks (the planner adds decomposed ones)
FormationSpec[] formations        # formation requests
string[] vehicles                 # vehicles available to the mission (empty = all)
float64 time_limit                # s, 0 = none
float64 min_separation            # m, constraint
float64 survey_coverage_goal      # [0, 1]
