std_msgs/Header header
LinkQuality[] links
float64 mission_quality           # [0, 1], aggregate mission quality criterion
string[] alerts
