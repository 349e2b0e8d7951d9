# A no-fly or hazard zone: a vertical prism over a polygon, or a circle.
uint8 KIND_NO_FLY=0
uint8 KIND_HAZARD=1
uint8 KIND_BUILDING=2
string zone_id
uint8 kind
geometry_msgs/Point[] polygon     # m, ENU; empty = circle around `center`
geometry_msgs/Point center        # m, ENU
float64 radius                    # m (circle)
float64 floor                     # m, ENU z of the bottom
float64 ceiling                   # m, ENU z of the top
float64 hazard_cost               # cost weight per metre inside (hazard)
